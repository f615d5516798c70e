//! Which conic programs the structured solver takes, and their data laid out by block.
//!
//! A program belongs to the class when its columns fall into small blocks (at most
//! [`MAX_BLOCK`] columns: one contact's three forces, or one extra variable such as a
//! wrench error or the margin's multiple) such that every inequality row and every
//! second-order cone touches one block only, and `P` has no entry between blocks. The
//! rows that couple blocks are then the zero-cone rows (the 6 equilibrium rows), at most
//! [`MAX_COUPLING`] of them. The blocks are found from the pattern alone (a union-find
//! over the columns each non-zero-cone row and each cone touches), so any program of this
//! shape qualifies, whatever `program.rs` calls it; anything else is refused and goes to
//! Clarabel.
//!
//! Inside the solver every block has 3 columns, or 4 (a soft finger's forces and its
//! torsion), at `offset..offset + width`: a smaller block (a wrench error, the margin's
//! multiple) is padded to 3 with columns that nothing touches and `P` holds at 1 (their
//! optimum is 0, and they add nothing to any product), so that every kernel works on
//! fixed 3- or 4-vectors at known places ([`by_width`]), with no gather or scatter
//! through column lists. [`Layout::unpad`] gives the program's `x`. The main program's
//! columns already are its contacts' forces in order, each soft finger's torsion last:
//! there the variables of a point-contact program are the program's, in its order.
//!
//! Loading reuses the vectors of the previous load: once a workspace has held a program
//! of a given size, loading another of that size allocates nothing.

use super::super::program::{Cone, ConicProgram};

/// The largest block: a soft finger's three local forces and its torsion.
pub(super) const MAX_BLOCK: usize = 4;
/// The most coupling rows the dense Schur complement takes (ours have 6).
pub(super) const MAX_COUPLING: usize = 24;

/// Why a program is outside the class.
pub(super) type Unsupported = &'static str;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    Zero,
    Nonnegative,
    SecondOrder,
}

/// One cone of the program, in its row order.
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub(super) kind: Kind,
    pub(super) start: usize,
    pub(super) dim: usize,
}

/// A set of at most [`MAX_BLOCK`] columns that only coupling rows tie to others.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Block {
    /// How many of its `width` variables are the program's (the rest pad it).
    pub(super) size: usize,
    /// 3, or 4 for a block of 4 columns.
    pub(super) width: usize,
    /// Its first variable.
    pub(super) offset: usize,
    /// Its quadratic part, dense and row-major, `width x width` of stride `width`.
    pub(super) p: [f64; MAX_BLOCK * MAX_BLOCK],
}

/// Runs `$body` with `$w` the const block width `$width` (3 or 4), so that the block
/// kernels work on arrays of a known size.
macro_rules! by_width {
    ($width:expr, $w:ident => $body:expr) => {
        if $width == 3 {
            const $w: usize = 3;
            $body
        } else {
            const $w: usize = 4;
            $body
        }
    };
}
pub(super) use by_width;

/// The most rows a group of rows touching one block has: a soft finger's cone.
pub(super) const MAX_GROUP: usize = 4;

/// Rows of one cone that touch one block only, eliminated into it together: one
/// nonnegative row, or a whole second-order cone (`a x_block + s = b` on them).
#[derive(Debug, Clone, Copy)]
pub(super) struct Group {
    /// The cone's index in the program's cones, and the group's first row within it.
    pub(super) cone: usize,
    pub(super) first: usize,
    /// The program's rows `start..start + dim`.
    pub(super) start: usize,
    pub(super) dim: usize,
    pub(super) block: usize,
    /// `A` on these rows and the block's variables, row `i` at `MAX_BLOCK * i` (its first
    /// `width` entries used).
    pub(super) a: [f64; MAX_GROUP * MAX_BLOCK],
}

impl Group {
    pub(super) fn rows(&self) -> std::ops::Range<usize> {
        self.start..self.start + self.dim
    }
}

/// A program of the class, by block.
#[derive(Debug, Default)]
pub(super) struct Layout {
    /// The solver's variables: 3 or 4 per block.
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) spans: Vec<Span>,
    pub(super) blocks: Vec<Block>,
    /// For each program column, its block and place in it (variable `3 block + place`).
    pub(super) column_place: Vec<(usize, usize)>,
    /// The coupling (zero-cone) rows, in row order.
    pub(super) coupling: Vec<usize>,
    /// Coupling rows restricted to each block: block `b`'s `nc x width` from
    /// `nc * offset`, `[coupling row][place]`.
    pub(super) coupling_a: Vec<f64>,
    /// The groups of rows each eliminated into one block, sorted by block (in row order
    /// within it); `groups_of[b]..groups_of[b + 1]` are block b's.
    pub(super) groups: Vec<Group>,
    pub(super) groups_of: Vec<usize>,
    pub(super) q: Vec<f64>,
    pub(super) b: Vec<f64>,
    /// `P` has no non-zero entry (a linear objective: the margin program).
    pub(super) linear: bool,
    // Scratch for loading.
    parent: Vec<usize>,
    first: Vec<usize>,
    /// Per row: its kind, its union-find group (a row, or a cone's first row) and its
    /// place (a coupling row's index, or a group's index and the row's offset in it).
    row_slot: Vec<(Kind, usize, usize, usize)>,
    block_of_root: Vec<usize>,
}

impl Layout {
    pub(super) fn nc(&self) -> usize {
        self.coupling.len()
    }

    /// Reads `program` into this layout, or says why it is outside the class.
    pub(super) fn load(&mut self, program: &ConicProgram) -> Result<(), Unsupported> {
        let (n, m) = (program.a.ncols, program.a.nrows);
        if program.p.nrows != n || program.p.ncols != n || program.q.len() != n {
            return Err("the objective does not match the constraint matrix");
        }
        if program.b.len() != m || n == 0 {
            return Err("the program is empty or its right-hand side does not match");
        }
        self.m = m;
        // Cones in row order; each row's slot, and the groups of rows in row order.
        self.spans.clear();
        self.row_slot.clear();
        self.groups.clear();
        let mut start = 0;
        let mut zeros = 0;
        for (index, cone) in program.cones.iter().enumerate() {
            let (kind, dim) = match *cone {
                Cone::Zero(rows) => (Kind::Zero, rows),
                Cone::Nonnegative(rows) => (Kind::Nonnegative, rows),
                Cone::SecondOrder(rows) => (Kind::SecondOrder, rows),
            };
            if kind == Kind::SecondOrder && !(3..=MAX_GROUP).contains(&dim) {
                return Err("a second-order cone is not 3- or 4-dimensional");
            }
            self.spans.push(Span { kind, start, dim });
            let group = |first: usize, start: usize, dim: usize| Group {
                cone: index,
                first,
                start,
                dim,
                block: usize::MAX,
                a: [0.0; MAX_GROUP * MAX_BLOCK],
            };
            match kind {
                Kind::Zero => {
                    for offset in 0..dim {
                        self.row_slot
                            .push((kind, start + offset, zeros + offset, 0));
                    }
                    zeros += dim;
                }
                Kind::Nonnegative => {
                    for offset in 0..dim {
                        self.row_slot
                            .push((kind, start + offset, self.groups.len(), 0));
                        self.groups.push(group(offset, start + offset, 1));
                    }
                }
                Kind::SecondOrder => {
                    for offset in 0..dim {
                        self.row_slot.push((kind, start, self.groups.len(), offset));
                    }
                    self.groups.push(group(0, start, dim));
                }
            }
            start += dim;
        }
        if start != m {
            return Err("the cones do not cover the rows");
        }
        // Union-find over the columns: each nonnegative row, each cone, and each entry
        // of P ties the columns it touches (a group's first column stands for it).
        self.parent.clear();
        self.parent.extend(0..n);
        self.first.clear();
        self.first.resize(m, usize::MAX);
        for &(row, column, value) in &program.a.entries {
            if row >= m || column >= n || !value.is_finite() {
                return Err("an entry of A is out of range or not finite");
            }
            let (kind, group, _, _) = self.row_slot[row];
            if kind == Kind::Zero {
                continue;
            }
            if self.first[group] == usize::MAX {
                self.first[group] = column;
            } else {
                union(&mut self.parent, self.first[group], column);
            }
        }
        for &(row, column, value) in &program.p.entries {
            if row >= n || column >= n || !value.is_finite() {
                return Err("an entry of P is out of range or not finite");
            }
            union(&mut self.parent, row, column);
        }
        // Blocks from the components, in column order.
        self.block_of_root.clear();
        self.block_of_root.resize(n, usize::MAX);
        self.blocks.clear();
        self.column_place.clear();
        for column in 0..n {
            let root = find(&mut self.parent, column);
            if self.block_of_root[root] == usize::MAX {
                self.block_of_root[root] = self.blocks.len();
                self.blocks.push(Block::default());
            }
            let index = self.block_of_root[root];
            let block = &mut self.blocks[index];
            if block.size == MAX_BLOCK {
                return Err("a block of columns tied by inequalities is larger than 4");
            }
            self.column_place.push((index, block.size));
            block.size += 1;
        }
        let blocks = self.blocks.len();
        let mut offset = 0;
        for block in &mut self.blocks {
            block.width = block.size.max(3);
            block.offset = offset;
            offset += block.width;
        }
        self.n = offset;
        self.linear = true;
        for &(row, column, value) in &program.p.entries {
            let (block, i) = self.column_place[row];
            let (_, j) = self.column_place[column];
            let block = &mut self.blocks[block];
            block.p[block.width * i + j] += value;
            if value != 0.0 {
                self.linear = false;
            }
        }
        // The padding's columns: held at 0 by a unit diagonal and a zero gradient.
        for block in &mut self.blocks {
            for place in block.size..block.width {
                block.p[(block.width + 1) * place] = 1.0;
            }
        }
        // Coupling rows, and each row's slot.
        self.coupling.clear();
        for span in &self.spans {
            if span.kind == Kind::Zero {
                self.coupling.extend(span.start..span.start + span.dim);
            }
        }
        let nc = self.coupling.len();
        if nc > MAX_COUPLING {
            return Err("more equality rows than the dense Schur complement takes");
        }
        self.coupling_a.clear();
        self.coupling_a.resize(nc * self.n, 0.0);
        // The groups' entries, then the groups sorted by block (an unstable sort on a
        // unique key: no allocation).
        for &(row, column, value) in &program.a.entries {
            let (kind, _, position, offset) = self.row_slot[row];
            let (block, place) = self.column_place[column];
            match kind {
                Kind::Zero => {
                    let Block { width, offset, .. } = self.blocks[block];
                    self.coupling_a[nc * offset + width * position + place] += value;
                }
                Kind::Nonnegative | Kind::SecondOrder => {
                    let group = &mut self.groups[position];
                    debug_assert!(group.block == usize::MAX || group.block == block);
                    group.block = block;
                    group.a[MAX_BLOCK * offset + place] += value;
                }
            }
        }
        if self.groups.iter().any(|group| group.block == usize::MAX) {
            return Err("an inequality touches no variable");
        }
        self.groups
            .sort_unstable_by_key(|group| (group.block, group.start));
        ranges(
            &mut self.groups_of,
            self.groups.iter().map(|group| group.block),
            blocks,
        );
        self.q.clear();
        self.q.resize(self.n, 0.0);
        for (column, &value) in program.q.iter().enumerate() {
            let (block, place) = self.column_place[column];
            self.q[self.blocks[block].offset + place] = value;
        }
        self.b.clear();
        self.b.extend_from_slice(&program.b);
        if self.q.iter().chain(&self.b).any(|value| !value.is_finite()) {
            return Err("q or b is not finite");
        }
        Ok(())
    }

    /// Block `b`'s `nc x width` coupling rows.
    pub(super) fn coupling_of(&self, b: usize) -> &[f64] {
        let Block { width, offset, .. } = self.blocks[b];
        let nc = self.nc();
        &self.coupling_a[nc * offset..nc * (offset + width)]
    }

    /// The groups of block `b`.
    pub(super) fn groups_of(&self, b: usize) -> &[Group] {
        &self.groups[self.groups_of[b]..self.groups_of[b + 1]]
    }

    /// `out = alpha * A x + beta * out`.
    pub(super) fn a_mul(&self, x: &[f64], out: &mut [f64], alpha: f64, beta: f64) {
        for value in out.iter_mut() {
            *value *= beta;
        }
        for (b, block) in self.blocks.iter().enumerate() {
            by_width!(block.width, W => {
                let xb = block_x::<W>(x, block.offset);
                for (k, a) in self.coupling_of(b).chunks_exact(W).enumerate() {
                    out[self.coupling[k]] += alpha * dot::<W>(a, &xb);
                }
                for group in self.groups_of(b) {
                    let y = &mut out[group.rows()];
                    for (i, value) in y.iter_mut().enumerate() {
                        *value += alpha * dot::<W>(&group.a[MAX_BLOCK * i..], &xb);
                    }
                }
            })
        }
    }

    /// `out = alpha * A^T z + beta * out`.
    pub(super) fn at_mul(&self, z: &[f64], out: &mut [f64], alpha: f64, beta: f64) {
        for value in out.iter_mut() {
            *value *= beta;
        }
        for (b, block) in self.blocks.iter().enumerate() {
            by_width!(block.width, W => {
                let mut sum = [0.0; W];
                for (k, a) in self.coupling_of(b).chunks_exact(W).enumerate() {
                    let zk = z[self.coupling[k]];
                    for place in 0..W {
                        sum[place] += a[place] * zk;
                    }
                }
                for group in self.groups_of(b) {
                    let zg = &z[group.rows()];
                    for (i, &zi) in zg.iter().enumerate() {
                        for place in 0..W {
                            sum[place] += group.a[MAX_BLOCK * i + place] * zi;
                        }
                    }
                }
                let y = &mut out[block.offset..block.offset + W];
                for place in 0..W {
                    y[place] += alpha * sum[place];
                }
            })
        }
    }

    /// `out = P x`.
    pub(super) fn p_mul(&self, x: &[f64], out: &mut [f64]) {
        for block in &self.blocks {
            by_width!(block.width, W => {
                let xb = block_x::<W>(x, block.offset);
                let y = &mut out[block.offset..block.offset + W];
                for (i, value) in y.iter_mut().enumerate() {
                    *value = dot::<W>(&block.p[W * i..], &xb);
                }
            })
        }
    }

    /// `x^T P y`.
    pub(super) fn quad(&self, x: &[f64], y: &[f64]) -> f64 {
        let mut sum = 0.0;
        for block in &self.blocks {
            by_width!(block.width, W => {
                let (xb, yb) = (&x[block.offset..], block_x::<W>(y, block.offset));
                for i in 0..W {
                    sum += xb[i] * dot::<W>(&block.p[W * i..], &yb);
                }
            })
        }
        sum
    }

    /// The program's `x` from the solver's variables.
    pub(super) fn unpad(&self, x: &[f64]) -> Vec<f64> {
        self.column_place
            .iter()
            .map(|&(block, place)| x[self.blocks[block].offset + place])
            .collect()
    }
}

/// The `W` variables from `offset`.
#[inline]
pub(super) fn block_x<const W: usize>(x: &[f64], offset: usize) -> [f64; W] {
    let mut xb = [0.0; W];
    xb.copy_from_slice(&x[offset..offset + W]);
    xb
}

/// `a . b` over the first `W` entries, summed from the first on.
#[inline]
pub(super) fn dot<const W: usize>(a: &[f64], b: &[f64; W]) -> f64 {
    let mut sum = a[0] * b[0];
    for i in 1..W {
        sum += a[i] * b[i];
    }
    sum
}

fn find(parent: &mut [usize], mut column: usize) -> usize {
    while parent[column] != column {
        parent[column] = parent[parent[column]];
        column = parent[column];
    }
    column
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb)] = ra.min(rb);
    }
}

/// `out[b]..out[b + 1]`: the positions of block `b` in a list sorted by block.
fn ranges(out: &mut Vec<usize>, keys: impl Iterator<Item = usize>, blocks: usize) {
    out.clear();
    out.resize(blocks + 1, 0);
    for key in keys {
        out[key + 1] += 1;
    }
    for b in 0..blocks {
        out[b + 1] += out[b];
    }
}
