//! A controller's output over one or two of its inputs with the others held: MATLAB's `gensurf`
//! view as numbers, which `report::plots::surfaces` draws.

use super::{ActorOrCritic, Controller, feature_unit};

/// One input swept over its range.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Position among the controller's inputs.
    pub input: usize,
    pub name: String,
    pub unit: &'static str,
    pub lo: f32,
    pub hi: f32,
    /// Where the output is sampled: cell centres over two inputs (each sample colours one cell
    /// of the heat map and the contours are drawn through the centres), both ends included
    /// over one.
    pub points: Vec<f32>,
}

impl Axis {
    fn new(controller: &Controller, input: usize, samples: usize, cell_centres: bool) -> Self {
        let section = &controller.inputs[input];
        let [lo, hi] = section.range;
        let points = (0..samples)
            .map(|k| match cell_centres {
                true => lo + (k as f32 + 0.5) * (hi - lo) / samples as f32,
                false => lo + k as f32 * (hi - lo) / (samples - 1).max(1) as f32,
            })
            .collect();
        Self {
            input,
            name: section.name.clone(),
            unit: feature_unit(section.feature),
            lo,
            hi,
            points,
        }
    }

    /// `name (unit)`, for an axis title.
    pub fn label(&self) -> String {
        format!("{} ({})", self.name, self.unit)
    }
}

/// Sampled outputs of one controller.
#[derive(Clone, Debug)]
pub struct Surface {
    pub output: ActorOrCritic,
    pub x: Axis,
    pub y: Option<Axis>,
    /// `values[j · x.points.len() + i]` at `(x.points[i], y.points[j])`; one row without `y`.
    pub values: Vec<f64>,
    /// The other inputs and the values they are held at, in input order.
    pub held: Vec<(String, f32)>,
}

impl Surface {
    /// Every sample the same value: over this slice the controller's rules were never updated
    /// (still zero from scratch, or never visited), so a plot shows one colour.
    pub fn is_flat(&self) -> bool {
        self.values.windows(2).all(|w| w[0] == w[1])
    }

    /// `output` of `controller` over input `x` (and `y`), `samples` points per axis, the other
    /// inputs held at their values in `at` (one per input; those of `x` and `y` are ignored).
    pub fn sample(
        controller: &Controller,
        output: ActorOrCritic,
        x: usize,
        y: Option<usize>,
        at: &[f32],
        samples: usize,
    ) -> Self {
        let two = y.is_some();
        let x_axis = Axis::new(controller, x, samples, two);
        let y_axis = y.map(|y| Axis::new(controller, y, samples, true));
        let rows: &[f32] = y_axis.as_ref().map_or(&[f32::NAN], |a| &a.points);
        let mut state = at.to_vec();
        let mut fired = controller.fired_rules();
        let mut values = Vec::with_capacity(x_axis.points.len() * rows.len());
        for &row in rows {
            if let Some(y) = y {
                state[y] = row;
            }
            for &column in &x_axis.points {
                state[x] = column;
                values.push(f64::from(output.of(controller.output(&state, &mut fired))));
            }
        }
        let held = controller
            .inputs
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != x && Some(i) != y)
            .map(|(i, section)| (section.name.clone(), at[i]))
            .collect();
        Self {
            output,
            x: x_axis,
            y: y_axis,
            values,
            held,
        }
    }

    /// The smallest and largest sampled value.
    pub fn extent(&self) -> (f64, f64) {
        self.values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// The held inputs in words: `heading = 0, dx_pursuer2 = -5 m`.
    pub fn held_text(&self, controller: &Controller) -> String {
        self.held
            .iter()
            .map(|(name, value)| {
                let unit = controller
                    .inputs
                    .iter()
                    .find(|i| &i.name == name)
                    .map_or("", |i| feature_unit(i.feature));
                format!("{name} = {} {unit}", crate::text::number(f64::from(*value)))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}
