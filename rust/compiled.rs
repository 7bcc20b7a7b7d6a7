//! Tables compiled from the transitions (the next-unit table, the learned
//! chain) on first use and kept current lazily: a training step only marks
//! the columns it changed (a few dozen flags), and the next use refreshes
//! those columns once, however many steps marked them. Training with a
//! planner in use then costs what it costs without one.

use std::sync::{Arc, Mutex, PoisonError};

/// What changed since a table was last current.
pub(crate) struct Changes<'a> {
    /// Cells `a * N + s` whose column of `T_a` learned.
    pub(crate) cells: &'a [usize],
    /// Whether the learned ends changed.
    pub(crate) ends: bool,
}

/// A table and the changes it has not seen yet.
#[derive(Debug)]
struct Slot<T> {
    table: Arc<T>,
    dirty: Vec<bool>,
    pending: Vec<usize>,
    ends: bool,
}

/// A lazily compiled, lazily refreshed table (see the module documentation).
/// A clone starts empty: it is compiled again on first use.
#[derive(Debug)]
pub(crate) struct Lazy<T>(Mutex<Option<Slot<T>>>);

impl<T> Default for Lazy<T> {
    fn default() -> Self {
        Self(Mutex::new(None))
    }
}

impl<T> Clone for Lazy<T> {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<T: Clone> Lazy<T> {
    /// The current table: `build` on first use, `refresh` with the changes
    /// marked since the last use (if any), otherwise as it is.
    pub(crate) fn get(
        &self,
        build: impl FnOnce() -> T,
        refresh: impl FnOnce(&mut T, Changes<'_>),
    ) -> Arc<T> {
        let mut slot = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let slot = slot.get_or_insert_with(|| Slot {
            table: Arc::new(build()),
            dirty: Vec::new(),
            pending: Vec::new(),
            ends: false,
        });
        if !slot.pending.is_empty() || slot.ends {
            refresh(
                Arc::make_mut(&mut slot.table),
                Changes {
                    cells: &slot.pending,
                    ends: slot.ends,
                },
            );
            for &cell in &slot.pending {
                slot.dirty[cell] = false;
            }
            slot.pending.clear();
            slot.ends = false;
        }
        Arc::clone(&slot.table)
    }

    /// Marks the columns of action `a` at `units` (of `n_units`) changed,
    /// if the table was compiled.
    pub(crate) fn mark_columns(&mut self, a: usize, units: &[usize], n_units: usize, cells: usize) {
        let Some(slot) = self.slot() else {
            return;
        };
        if slot.dirty.len() != cells {
            slot.dirty = vec![false; cells];
        }
        for &s in units {
            let cell = a * n_units + s;
            if !slot.dirty[cell] {
                slot.dirty[cell] = true;
                slot.pending.push(cell);
            }
        }
    }

    /// Marks the learned ends changed, if the table was compiled.
    pub(crate) fn mark_ends(&mut self) {
        if let Some(slot) = self.slot() {
            slot.ends = true;
        }
    }

    /// Forgets the table: it is compiled anew on next use.
    pub(crate) fn clear(&mut self) {
        *self.0.get_mut().unwrap_or_else(PoisonError::into_inner) = None;
    }

    fn slot(&mut self) -> Option<&mut Slot<T>> {
        self.0
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .as_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_is_built_once_and_refreshed_with_each_marked_column_once() {
        let mut lazy: Lazy<Vec<u32>> = Lazy::default();
        lazy.mark_columns(0, &[1], 4, 8);
        let built = lazy.get(|| vec![0; 8], |_, _| panic!("nothing marked"));
        assert_eq!(*built, vec![0; 8]);
        lazy.mark_columns(1, &[2, 3], 4, 8);
        lazy.mark_columns(1, &[3], 4, 8);
        lazy.mark_ends();
        let refreshed = lazy.get(
            || unreachable!("built already"),
            |t, changes| {
                assert_eq!(changes.cells, &[6, 7]);
                assert!(changes.ends);
                for &c in changes.cells {
                    t[c] += 1;
                }
            },
        );
        assert_eq!(*refreshed, vec![0, 0, 0, 0, 0, 0, 1, 1]);
        assert_eq!(*built, vec![0; 8], "a table handed out does not change");
        let again = lazy.get(|| unreachable!(), |_, _| panic!("nothing marked"));
        assert!(Arc::ptr_eq(&again, &refreshed));
        lazy.clear();
        assert_eq!(*lazy.get(|| vec![9], |_, _| {}), vec![9]);
    }
}
