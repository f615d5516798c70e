// Number formats shared by the page's panels.

/** A norm with 10 significant digits (the API's numbers compare to 7 and more). */
export function fmtNorm(v) {
  return typeof v === 'number' && Number.isFinite(v) ? v.toPrecision(10) : '—';
}

/** A short number for tables and axes. */
export function fmtShort(v, digits = 6) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-4) return v.toExponential(digits - 1);
  return Number(v.toPrecision(digits)).toString();
}

/** A relative gap: 3 significant digits, scientific below 1e-3. */
export function fmtGap(v) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  const a = Math.abs(v);
  if (a !== 0 && a < 1e-3) return v.toExponential(2);
  return v.toPrecision(3);
}

export function fmtInt(v) {
  return typeof v === 'number' && Number.isFinite(v) ? Math.round(v).toLocaleString('en-US') : '—';
}

/** An axis tick: short (100k, 2.5M) so that neighbouring labels do not run together. */
export function fmtAxis(v) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '';
  const a = Math.abs(v);
  if (a >= 1e6) return `${Number((v / 1e6).toPrecision(3))}M`;
  if (a >= 1e4) return `${Number((v / 1e3).toPrecision(3))}k`;
  return fmtShort(v, 4);
}
