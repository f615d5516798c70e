//! A small chart of recent values in eight block heights (`▁▂▃▄▅▆▇█`), scaled to
//! their own range: `watch` draws the recent convergence with it.

use std::collections::VecDeque;

const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

#[derive(Debug, Clone)]
pub struct Sparkline {
    values: VecDeque<f64>,
    width: usize,
}

impl Sparkline {
    /// A sparkline of the last `width` values.
    pub fn new(width: usize) -> Sparkline {
        Sparkline {
            values: VecDeque::with_capacity(width),
            width,
        }
    }

    /// Adds a value, dropping the oldest beyond the width; a non-finite one is skipped
    /// (it has no height).
    pub fn push(&mut self, value: f64) {
        if !value.is_finite() || self.width == 0 {
            return;
        }
        if self.values.len() == self.width {
            self.values.pop_front();
        }
        self.values.push_back(value);
    }

    pub fn clear(&mut self) {
        self.values.clear();
    }

    /// The bars, the lowest value `▁` and the highest `█`; all `▁` when they are equal.
    pub fn render(&self) -> String {
        let low = self.values.iter().copied().fold(f64::INFINITY, f64::min);
        let high = self
            .values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let top = (BARS.len() - 1) as f64;
        self.values
            .iter()
            .map(|value| {
                let level = if high > low {
                    ((value - low) / (high - low) * top).round() as usize
                } else {
                    0
                };
                BARS[level.min(BARS.len() - 1)]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_scale_to_their_range_and_old_ones_scroll_out() {
        let mut sparkline = Sparkline::new(4);
        for value in [0.0, 1.0, 2.0, 3.0, 7.0] {
            sparkline.push(value);
        }
        assert_eq!(sparkline.render(), "▁▂▃█");
        sparkline.push(f64::NAN);
        assert_eq!(sparkline.render().chars().count(), 4);
        sparkline.clear();
        sparkline.push(5.0);
        sparkline.push(5.0);
        assert_eq!(sparkline.render(), "▁▁");
    }
}
