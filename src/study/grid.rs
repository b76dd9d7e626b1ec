//! A study's jobs, point-major, then condition, then trial: the one place where a job's index in
//! the engine's flat list and its (point, condition, trial) key are converted, both ways.

/// A job's place in a study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JobKey<C> {
    /// The grid point (0 for an experiment).
    pub point: usize,
    pub condition: C,
    pub trial: u32,
}

/// Every (point, condition, trial) of a study, in job order.
#[derive(Clone, Debug, PartialEq)]
pub struct JobGrid<C> {
    pub points: usize,
    /// Each point's conditions, in job order.
    pub conditions: Vec<C>,
    pub trials: u32,
}

impl<C: Copy + PartialEq> JobGrid<C> {
    pub fn new(points: usize, conditions: Vec<C>, trials: u32) -> Self {
        Self {
            points,
            conditions,
            trials,
        }
    }

    /// How many jobs the grid holds.
    pub fn len(&self) -> usize {
        self.cell_count() * self.trials as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn cell_count(&self) -> usize {
        self.points * self.conditions.len()
    }

    /// The key of job `job` (below `len()`).
    pub fn key(&self, job: usize) -> JobKey<C> {
        let trials = self.trials as usize;
        let cell = job / trials;
        JobKey {
            point: cell / self.conditions.len(),
            condition: self.conditions[cell % self.conditions.len()],
            trial: (job % trials) as u32,
        }
    }

    /// The job of `key`; `None` where its point, condition or trial is not in the grid.
    pub fn index(&self, key: JobKey<C>) -> Option<usize> {
        let cell = self.cell(key.point, key.condition)?;
        (key.trial < self.trials).then(|| cell * self.trials as usize + key.trial as usize)
    }

    /// Every key, in job order.
    pub fn keys(&self) -> impl Iterator<Item = JobKey<C>> + '_ {
        (0..self.len()).map(|job| self.key(job))
    }

    fn cell(&self, point: usize, condition: C) -> Option<usize> {
        let c = self.conditions.iter().position(|&k| k == condition)?;
        (point < self.points).then(|| point * self.conditions.len() + c)
    }

    /// `items`, one per job in job order, grouped by (point, condition), each group in trial
    /// order.
    pub fn cells<T>(&self, items: impl IntoIterator<Item = T>) -> Cells<C, T> {
        let mut items = items.into_iter();
        let cells = (0..self.cell_count())
            .map(|_| items.by_ref().take(self.trials as usize).collect())
            .collect();
        Cells {
            grid: self.clone(),
            cells,
        }
    }
}

/// One list per (point, condition) of a grid, each in trial order.
#[derive(Clone, Debug, PartialEq)]
pub struct Cells<C, T> {
    grid: JobGrid<C>,
    cells: Vec<Vec<T>>,
}

impl<C: Copy + PartialEq, T> Cells<C, T> {
    /// The list of (`point`, `condition`); `None` where the grid has no such cell.
    pub fn get_mut(&mut self, point: usize, condition: C) -> Option<&mut Vec<T>> {
        let cell = self.grid.cell(point, condition)?;
        self.cells.get_mut(cell)
    }

    /// Takes the list of (`point`, `condition`) out, leaving it empty.
    pub fn take(&mut self, point: usize, condition: C) -> Option<Vec<T>> {
        self.get_mut(point, condition).map(std::mem::take)
    }

    /// Each point's lists, one per condition in the grid's order.
    pub fn points(&self) -> impl Iterator<Item = &[Vec<T>]> {
        self.cells.chunks(self.grid.conditions.len().max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_indices_convert_both_ways_point_major_then_condition_then_trial() {
        let grid = JobGrid::new(2, vec!['f', 's', 'c'], 4);
        assert_eq!(grid.len(), 24);
        assert_eq!(
            grid.key(13),
            JobKey {
                point: 1,
                condition: 'f',
                trial: 1
            }
        );
        assert_eq!(
            grid.key(11),
            JobKey {
                point: 0,
                condition: 'c',
                trial: 3
            }
        );
        for (job, key) in grid.keys().enumerate() {
            assert_eq!(grid.index(key), Some(job));
        }
        let outside = |point, condition, trial| JobKey {
            point,
            condition,
            trial,
        };
        assert_eq!(grid.index(outside(2, 'f', 0)), None);
        assert_eq!(grid.index(outside(0, 'x', 0)), None);
        assert_eq!(grid.index(outside(0, 'f', 4)), None);
    }

    #[test]
    fn cells_group_results_by_point_and_condition() {
        let grid = JobGrid::new(2, vec!['f', 's'], 3);
        let mut cells = grid.cells(0..grid.len());
        assert_eq!(cells.take(1, 's'), Some(vec![9, 10, 11]));
        assert_eq!(cells.take(1, 's'), Some(vec![]));
        cells.get_mut(0, 'f').unwrap().push(99);
        let points: Vec<&[Vec<usize>]> = cells.points().collect();
        assert_eq!(points[0], [vec![0, 1, 2, 99], vec![3, 4, 5]]);
        assert_eq!(points[1], [vec![6, 7, 8], vec![]]);
        assert_eq!(cells.take(0, 'x'), None);
    }
}
