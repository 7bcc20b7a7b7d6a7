//! The map's lattice: unit index j <-> grid position (row, col) = (j / cols, j % cols).

/// A rectangular `rows x cols` lattice of units, numbered row by row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    rows: usize,
    cols: usize,
}

impl Grid {
    /// A lattice of `rows x cols` units; both must be >= 1 (checked by the params).
    pub(crate) fn new(rows: usize, cols: usize) -> Self {
        debug_assert!(rows >= 1 && cols >= 1);
        Self { rows, cols }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of units N.
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// Always false: a lattice has at least one unit.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Grid position `(row, col)` of unit `j`.
    pub fn position(&self, j: usize) -> (usize, usize) {
        (j / self.cols, j % self.cols)
    }

    /// Squared Euclidean lattice distance `||pos(i) - pos(j)||^2`.
    pub fn squared_distance(&self, i: usize, j: usize) -> usize {
        let ((ri, ci), (rj, cj)) = (self.position(i), self.position(j));
        ri.abs_diff(rj).pow(2) + ci.abs_diff(cj).pow(2)
    }

    /// Whether `i` and `j` are distinct 8-neighbours (Chebyshev distance 1),
    /// the neighbourhood MiniSom's topographic error uses on a rectangular grid.
    pub fn are_neighbours(&self, i: usize, j: usize) -> bool {
        let ((ri, ci), (rj, cj)) = (self.position(i), self.position(j));
        i != j && ri.abs_diff(rj) <= 1 && ci.abs_diff(cj) <= 1
    }

    /// The 8-neighbours of unit `j` that lie on the grid.
    pub fn neighbours(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        let (r, c) = self.position(j);
        let rows = r.saturating_sub(1)..=(r + 1).min(self.rows - 1);
        rows.flat_map(move |rr| {
            (c.saturating_sub(1)..=(c + 1).min(self.cols - 1)).map(move |cc| rr * self.cols + cc)
        })
        .filter(move |&k| k != j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_are_row_major() {
        let g = Grid::new(3, 4);
        assert_eq!(g.position(0), (0, 0));
        assert_eq!(g.position(5), (1, 1));
        assert_eq!(g.position(11), (2, 3));
        assert_eq!(g.squared_distance(0, 11), 4 + 9);
    }

    #[test]
    fn neighbours_are_the_8_neighbourhood_clipped_at_edges() {
        let g = Grid::new(3, 4);
        assert_eq!(g.neighbours(0).collect::<Vec<_>>(), vec![1, 4, 5]);
        assert_eq!(g.neighbours(5).count(), 8);
        assert!(g.are_neighbours(0, 5));
        assert!(!g.are_neighbours(0, 2));
        assert!(!g.are_neighbours(3, 4), "row wrap-around is not adjacency");
        assert!(!g.are_neighbours(5, 5));
    }
}
