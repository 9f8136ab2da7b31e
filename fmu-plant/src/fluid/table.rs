//! Uniform-grid cubic Hermite interpolation in one and two dimensions, and the parser of the
//! generated table files.
//!
//! Written here rather than taken from a crate: the crates on crates.io that interpolate (ninterp,
//! splines, enterpolation) offer either linear/2-D-linear schemes or 1-D splines, none a C1 2-D
//! scheme that also returns the partial derivatives of the interpolant itself. A Hermite patch on a
//! uniform grid is short, allocation-free, and indexes the cell directly (no search).
//!
//! Node slopes come from 4th-order finite differences of the node values (one-sided 5-point
//! stencils at the edges), the cross derivative from the same operator applied to the x-slopes.
//! Neighbouring cells share node values and slopes, so the interpolant is C1 everywhere, and the
//! derivatives returned are the exact derivatives of the polynomial that is evaluated.

/// 4th-order first derivative per grid step (h = 1) of equally spaced samples.
pub(crate) fn fd_slopes(f: &[f64]) -> Vec<f64> {
    let n = f.len();
    assert!(n >= 5, "a table axis needs at least 5 nodes");
    (0..n)
        .map(|i| {
            if i >= 2 && i + 2 < n {
                (f[i - 2] - 8.0 * f[i - 1] + 8.0 * f[i + 1] - f[i + 2]) / 12.0
            } else if i == 0 {
                (-25.0 * f[0] + 48.0 * f[1] - 36.0 * f[2] + 16.0 * f[3] - 3.0 * f[4]) / 12.0
            } else if i == 1 {
                (-3.0 * f[0] - 10.0 * f[1] + 18.0 * f[2] - 6.0 * f[3] + f[4]) / 12.0
            } else if i == n - 1 {
                (25.0 * f[n - 1] - 48.0 * f[n - 2] + 36.0 * f[n - 3] - 16.0 * f[n - 4]
                    + 3.0 * f[n - 5])
                    / 12.0
            } else {
                (3.0 * f[n - 1] + 10.0 * f[n - 2] - 18.0 * f[n - 3] + 6.0 * f[n - 4] - f[n - 5])
                    / 12.0
            }
        })
        .collect()
}

/// Cubic Hermite basis at local coordinate t: values [h00, h10, h01, h11] and their t-derivatives.
#[inline]
fn basis(t: f64) -> ([f64; 4], [f64; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    (
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ],
        [
            6.0 * t2 - 6.0 * t,
            3.0 * t2 - 4.0 * t + 1.0,
            -6.0 * t2 + 6.0 * t,
            3.0 * t2 - 2.0 * t,
        ],
    )
}

/// Cell index and local coordinate on a uniform axis; outside the grid the end cells extend
/// (callers check ranges first, so this only serves the documented small margins).
#[inline]
fn locate(s: f64, n: usize) -> (usize, f64) {
    // Truncation is floor for s >= 0 and avoids a libm call; below 0 the first cell extends.
    let i = (s.max(0.0) as usize).min(n - 2);
    (i, s - i as f64)
}

/// A 1-D table of K columns on x_i = x0 + i dx.
#[derive(Debug)]
pub(crate) struct Hermite1<const K: usize> {
    pub x0: f64,
    pub dx: f64,
    /// Per node: values, then slopes per grid step.
    nodes: Vec<([f64; K], [f64; K])>,
}

impl<const K: usize> Hermite1<K> {
    pub fn new(x0: f64, dx: f64, columns: &[Vec<f64>; K]) -> Self {
        let n = columns[0].len();
        let slopes: Vec<Vec<f64>> = columns.iter().map(|c| fd_slopes(c)).collect();
        let nodes = (0..n)
            .map(|i| {
                (
                    std::array::from_fn(|k| columns[k][i]),
                    std::array::from_fn(|k| slopes[k][i]),
                )
            })
            .collect();
        Self { x0, dx, nodes }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn x_max(&self) -> f64 {
        self.x0 + (self.len() - 1) as f64 * self.dx
    }

    #[cfg(test)]
    pub fn node(&self, i: usize) -> &[f64; K] {
        &self.nodes[i].0
    }

    /// Values and d/dx of every column at x.
    #[inline]
    pub fn eval(&self, x: f64) -> ([f64; K], [f64; K]) {
        let (i, t) = locate((x - self.x0) / self.dx, self.nodes.len());
        let (b, db) = basis(t);
        let (f0, m0) = &self.nodes[i];
        let (f1, m1) = &self.nodes[i + 1];
        let inv = 1.0 / self.dx;
        let mut v = [0.0; K];
        let mut d = [0.0; K];
        for k in 0..K {
            v[k] = b[0] * f0[k] + b[1] * m0[k] + b[2] * f1[k] + b[3] * m1[k];
            d[k] = (db[0] * f0[k] + db[1] * m0[k] + db[2] * f1[k] + db[3] * m1[k]) * inv;
        }
        (v, d)
    }
}

impl<const K: usize> Hermite1<K> {
    /// Values and d/dx of the selected columns only (the single-phase hot path needs two).
    #[inline]
    pub fn eval_some<const M: usize>(&self, x: f64, cols: [usize; M]) -> ([f64; M], [f64; M]) {
        let (i, t) = locate((x - self.x0) / self.dx, self.nodes.len());
        let (b, db) = basis(t);
        let (f0, m0) = &self.nodes[i];
        let (f1, m1) = &self.nodes[i + 1];
        let inv = 1.0 / self.dx;
        let mut v = [0.0; M];
        let mut d = [0.0; M];
        for (m, &k) in cols.iter().enumerate() {
            v[m] = b[0] * f0[k] + b[1] * m0[k] + b[2] * f1[k] + b[3] * m1[k];
            d[m] = (db[0] * f0[k] + db[1] * m0[k] + db[2] * f1[k] + db[3] * m1[k]) * inv;
        }
        (v, d)
    }
}

/// Value, d/dx and d/dy of one column of a 2-D table.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Grad {
    pub v: f64,
    pub dx: f64,
    pub dy: f64,
}

/// A 2-D table of K columns on (x0 + i dx, y0 + j dy), j fastest.
#[derive(Debug)]
pub(crate) struct Hermite2<const K: usize> {
    pub x0: f64,
    pub dx: f64,
    pub y0: f64,
    pub dy: f64,
    pub nx: usize,
    pub ny: usize,
    /// Per node and column: [f, f_x, f_y, f_xy] in grid steps.
    nodes: Vec<[[f64; 4]; K]>,
}

impl<const K: usize> Hermite2<K> {
    /// `values[k][i * ny + j]` is column k at node (i, j).
    pub fn new(
        x0: f64,
        dx: f64,
        y0: f64,
        dy: f64,
        nx: usize,
        ny: usize,
        values: &[Vec<f64>; K],
    ) -> Self {
        let mut nodes = vec![[[0.0; 4]; K]; nx * ny];
        for (k, col) in values.iter().enumerate() {
            assert_eq!(col.len(), nx * ny);
            let mut fx = vec![0.0; nx * ny];
            for j in 0..ny {
                let line: Vec<f64> = (0..nx).map(|i| col[i * ny + j]).collect();
                for (i, s) in fd_slopes(&line).into_iter().enumerate() {
                    fx[i * ny + j] = s;
                }
            }
            for i in 0..nx {
                let row = i * ny..(i + 1) * ny;
                let fy = fd_slopes(&col[row.clone()]);
                let fxy = fd_slopes(&fx[row]);
                for j in 0..ny {
                    let n = i * ny + j;
                    nodes[n][k] = [col[n], fx[n], fy[j], fxy[j]];
                }
            }
        }
        Self {
            x0,
            dx,
            y0,
            dy,
            nx,
            ny,
            nodes,
        }
    }

    /// Values and partial derivatives (per unit x and y) of the selected columns at (x, y).
    #[inline]
    pub fn eval_some<const M: usize>(&self, x: f64, y: f64, cols: [usize; M]) -> [Grad; M] {
        let (i, u) = locate((x - self.x0) / self.dx, self.nx);
        let (j, w) = locate((y - self.y0) / self.dy, self.ny);
        let (bu, dbu) = basis(u);
        let (bw, dbw) = basis(w);
        let corners = [
            (i * self.ny + j, 0usize, 0usize),
            (i * self.ny + j + 1, 0, 2),
            ((i + 1) * self.ny + j, 2, 0),
            ((i + 1) * self.ny + j + 1, 2, 2),
        ];
        let mut out = [Grad::default(); M];
        for &(n, a, b) in &corners {
            let node = &self.nodes[n];
            // Basis index a is the value weight, a + 1 the slope weight, per axis.
            let (pu, su, dpu, dsu) = (bu[a], bu[a + 1], dbu[a], dbu[a + 1]);
            let (pw, sw, dpw, dsw) = (bw[b], bw[b + 1], dbw[b], dbw[b + 1]);
            for (o, &k) in out.iter_mut().zip(&cols) {
                let [f, fx, fy, fxy] = node[k];
                o.v += pu * pw * f + su * pw * fx + pu * sw * fy + su * sw * fxy;
                o.dx += dpu * pw * f + dsu * pw * fx + dpu * sw * fy + dsu * sw * fxy;
                o.dy += pu * dpw * f + su * dpw * fx + pu * dsw * fy + su * dsw * fxy;
            }
        }
        let (ix, iy) = (1.0 / self.dx, 1.0 / self.dy);
        for o in &mut out {
            o.dx *= ix;
            o.dy *= iy;
        }
        out
    }
}

/// A 2-D table cut at fixed x: the x-basis computed once, for 1-D searches along y.
pub(crate) struct XCut<'a, const K: usize> {
    tab: &'a Hermite2<K>,
    i: usize,
    bu: [f64; 4],
}

impl<const K: usize> Hermite2<K> {
    pub fn cut(&self, x: f64) -> XCut<'_, K> {
        let (i, u) = locate((x - self.x0) / self.dx, self.nx);
        XCut {
            tab: self,
            i,
            bu: basis(u).0,
        }
    }
}

impl<const K: usize> XCut<'_, K> {
    /// Column k and its y-derivative at y, on this cut.
    #[inline]
    pub fn eval(&self, k: usize, y: f64) -> (f64, f64) {
        let t = self.tab;
        let (j, w) = locate((y - t.y0) / t.dy, t.ny);
        let (bw, dbw) = basis(w);
        let (mut v, mut d) = (0.0, 0.0);
        for (n, a, b) in [
            (self.i * t.ny + j, 0usize, 0usize),
            (self.i * t.ny + j + 1, 0, 2),
            ((self.i + 1) * t.ny + j, 2, 0),
            ((self.i + 1) * t.ny + j + 1, 2, 2),
        ] {
            let [f, fx, fy, fxy] = t.nodes[n][k];
            let (pu, su) = (self.bu[a], self.bu[a + 1]);
            let along = pu * f + su * fx; // weight of the y-value basis
            let across = pu * fy + su * fxy; // weight of the y-slope basis
            v += bw[b] * along + bw[b + 1] * across;
            d += dbw[b] * along + dbw[b + 1] * across;
        }
        (v, d / t.dy)
    }
}

/// Numbers of a generated table file: '#' lines are comments, the first other line is the
/// header (a keyword and numbers), the rest are rows of numbers. The generated files are ASCII,
/// so the ASCII splitting (a fifth of the parse time) reads them as the Unicode one would.
pub(crate) struct TableText<'a> {
    pub name: &'a str,
    lines: std::iter::Peekable<std::str::Lines<'a>>,
}

impl<'a> TableText<'a> {
    pub fn new(name: &'a str, text: &'a str) -> Self {
        Self {
            name,
            lines: text.lines().peekable(),
        }
    }

    fn next_line(&mut self) -> Option<&'a str> {
        loop {
            let l = self.lines.next()?.trim_ascii();
            if !l.is_empty() && !l.starts_with('#') {
                return Some(l);
            }
        }
    }

    /// A header line `keyword word...`, returned as its words after the keyword.
    pub fn header(&mut self, keyword: &str) -> Vec<&'a str> {
        let l = self
            .next_line()
            .unwrap_or_else(|| panic!("{}: missing '{keyword}' header", self.name));
        let mut w = l.split_ascii_whitespace();
        assert_eq!(
            w.next(),
            Some(keyword),
            "{}: expected '{keyword}' header",
            self.name
        );
        w.collect()
    }

    /// `n` rows of exactly `k` numbers, as columns.
    pub fn columns(&mut self, n: usize, k: usize) -> Vec<Vec<f64>> {
        let mut cols = vec![Vec::with_capacity(n); k];
        for r in 0..n {
            let l = self
                .next_line()
                .unwrap_or_else(|| panic!("{}: only {r} of {n} rows", self.name));
            let mut count = 0;
            for (c, w) in l.split_ascii_whitespace().enumerate() {
                let v: f64 = w
                    .parse()
                    .unwrap_or_else(|_| panic!("{}: bad number '{w}' in row {r}", self.name));
                assert!(v.is_finite() && c < k, "{}: bad row {r}", self.name);
                cols[c].push(v);
                count += 1;
            }
            assert_eq!(
                count, k,
                "{}: row {r} has {count} numbers, expected {k}",
                self.name
            );
        }
        cols
    }
}

pub(crate) fn num(name: &str, w: &str) -> f64 {
    w.parse()
        .unwrap_or_else(|_| panic!("{name}: bad header number '{w}'"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fd_slopes_exact_for_quartics() {
        // 5-point stencils are exact for polynomials up to degree 4.
        let f: Vec<f64> = (0..9)
            .map(|i| {
                let x = i as f64;
                0.5 * x.powi(4) - x.powi(3) + 2.0 * x - 1.0
            })
            .collect();
        for (i, s) in fd_slopes(&f).iter().enumerate() {
            let x = i as f64;
            let exact = 2.0 * x.powi(3) - 3.0 * x * x + 2.0;
            assert!((s - exact).abs() < 1e-9, "node {i}: {s} vs {exact}");
        }
    }

    #[test]
    fn hermite2_reproduces_bicubic_and_its_gradient() {
        // A cubic in each variable is reproduced exactly by the bicubic patch with exact slopes.
        let g = |x: f64, y: f64| x.powi(3) * y - 2.0 * x * y.powi(2) + y.powi(3) + 3.0;
        let (nx, ny, x0, dx, y0, dy) = (7, 9, -1.0, 0.5, 0.0, 0.25);
        let vals: Vec<f64> = (0..nx * ny)
            .map(|n| g(x0 + (n / ny) as f64 * dx, y0 + (n % ny) as f64 * dy))
            .collect();
        let t = Hermite2::<1>::new(x0, dx, y0, dy, nx, ny, &[vals]);
        for &(x, y) in &[(-0.8, 0.1), (0.33, 1.7), (1.99, 0.61), (0.0, 2.0)] {
            let [r] = t.eval_some(x, y, [0]);
            assert!((r.v - g(x, y)).abs() < 1e-9);
            assert!((r.dx - (3.0 * x * x * y - 2.0 * y * y)).abs() < 1e-9);
            assert!((r.dy - (x.powi(3) - 4.0 * x * y + 3.0 * y * y)).abs() < 1e-9);
        }
    }
}
