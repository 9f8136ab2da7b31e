//! Secondary fluids at about 1 bar, as C1 cubic Hermite splines in T from CoolProp tables:
//! evaporator side propylene glycol-water 60 % by mass (`INCOMP::MPG[0.6]`, -50 to +30 °C; it
//! freezes at -50 °C), condenser side air (`Air` at 1 bar, -30 to +90 °C: an air-cooled condenser, benchmark.md revision 2). Viscosity is
//! interpolated in ln μ (it spans two decades over the glycol range).
//!
//! The `*_cp`, `*_rho`, ... shorthands clamp T to the table range (documented, never NaN for
//! finite T); [`glycol`] and [`air`] return an error outside it.

use super::Loaded;

use super::FluidError;
use super::table::{Hermite1, TableText, num};

/// Properties of a secondary fluid at temperature `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondaryProps {
    pub t: f64,
    pub cp: f64,
    pub dcp_dt: f64,
    pub rho: f64,
    pub drho_dt: f64,
    /// Dynamic viscosity, Pa s.
    pub mu: f64,
    /// Thermal conductivity, W/(m K).
    pub k: f64,
}

// Columns.
const CP: usize = 0;
const RHO: usize = 1;
const LN_MU: usize = 2;
const K: usize = 3;

struct Tables {
    glycol: Hermite1<4>,
    air: Hermite1<4>,
}

static TABLES: Loaded<Tables> = Loaded::new();

fn tables() -> &'static Tables {
    TABLES.get(|| {
        let name = "secondary.txt";
        let mut t = TableText::new(name, include_str!("../../data/secondary.txt"));
        let mut read = |fluid: &str| {
            let h = t.header("table");
            assert_eq!(h[0], fluid, "{name}: expected the {fluid} table");
            let (t0, dt, n) = (num(name, h[2]), num(name, h[3]), num(name, h[4]) as usize);
            let mut c = t.columns(n, 5);
            c.remove(0);
            c[LN_MU] = c[LN_MU].iter().map(|mu| mu.ln()).collect();
            Hermite1::new(t0, dt, &c.try_into().expect("4 columns"))
        };
        let glycol = read("glycol");
        let air = read("air");
        Tables { glycol, air }
    })
}

pub(crate) fn preload() {
    tables();
}

/// See [`super::release`].
pub(crate) unsafe fn release() {
    unsafe { TABLES.release() }
}

fn props(tab: &Hermite1<4>, t: f64) -> SecondaryProps {
    let (v, d) = tab.eval(t);
    SecondaryProps {
        t,
        cp: v[0],
        dcp_dt: d[0],
        rho: v[1],
        drho_dt: d[1],
        mu: v[2].exp(),
        k: v[3],
    }
}

fn checked(
    function: &'static str,
    tab: &Hermite1<4>,
    t: f64,
) -> Result<SecondaryProps, FluidError> {
    if !(t >= tab.x0 && t <= tab.x_max()) {
        return Err(FluidError::new(
            function,
            format!(
                "temperature {t} K outside the table range [{:.2}, {:.2}] K",
                tab.x0,
                tab.x_max()
            ),
        ));
    }
    Ok(props(tab, t))
}

/// One column at T clamped to the table range (the shorthands need one property each).
fn clamped(tab: &Hermite1<4>, col: usize, t: f64) -> f64 {
    tab.eval_some(t.clamp(tab.x0, tab.x_max()), [col]).0[0]
}

/// Propylene glycol-water 60 % by mass at T (K), 223.15 to 303.15 K.
pub fn glycol(t: f64) -> Result<SecondaryProps, FluidError> {
    checked("glycol", &tables().glycol, t)
}

/// Air at 1 bar and T (K), 243.15 to 363.15 K.
pub fn air(t: f64) -> Result<SecondaryProps, FluidError> {
    checked("air", &tables().air, t)
}

/// Table temperature ranges (K): (glycol, air).
pub fn ranges() -> ((f64, f64), (f64, f64)) {
    let t = tables();
    ((t.glycol.x0, t.glycol.x_max()), (t.air.x0, t.air.x_max()))
}

/// Glycol cp, J/(kg K), T clamped to the table range.
pub fn glycol_cp(t: f64) -> f64 {
    clamped(&tables().glycol, CP, t)
}
/// Glycol density, kg/m³, T clamped to the table range.
pub fn glycol_rho(t: f64) -> f64 {
    clamped(&tables().glycol, RHO, t)
}
/// Glycol dynamic viscosity, Pa s, T clamped to the table range.
pub fn glycol_mu(t: f64) -> f64 {
    clamped(&tables().glycol, LN_MU, t).exp()
}
/// Glycol thermal conductivity, W/(m K), T clamped to the table range.
pub fn glycol_k(t: f64) -> f64 {
    clamped(&tables().glycol, K, t)
}
/// Air cp, J/(kg K), T clamped to the table range.
pub fn air_cp(t: f64) -> f64 {
    clamped(&tables().air, CP, t)
}
/// Air density, kg/m³, T clamped to the table range.
pub fn air_rho(t: f64) -> f64 {
    clamped(&tables().air, RHO, t)
}
/// Air dynamic viscosity, Pa s, T clamped to the table range.
pub fn air_mu(t: f64) -> f64 {
    clamped(&tables().air, LN_MU, t).exp()
}
/// Air thermal conductivity, W/(m K), T clamped to the table range.
pub fn air_k(t: f64) -> f64 {
    clamped(&tables().air, K, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coolprop_points_and_range_errors() {
        // PropsSI('C'/'D', 'T', T, 'P', 1e5, fluid), CoolProp 8.0.0, off-node temperatures.
        let g = glycol(228.15).unwrap();
        assert!((g.cp / 3047.354802787876 - 1.0).abs() < 1e-6);
        assert!((g.rho / 1076.0713607277746 - 1.0).abs() < 1e-6);
        assert!((g.mu / 2.0334516362309794 - 1.0).abs() < 1e-4);
        let w = air(333.4).unwrap();
        assert!((w.cp / 1008.0226746407554 - 1.0).abs() < 1e-6);
        assert!((w.rho / 1.044983603626793 - 1.0).abs() < 1e-6);
        // Glycol density falls with T, so its derivative is negative.
        assert!(g.drho_dt < 0.0);
        assert!(glycol(200.0).is_err() && air(f64::NAN).is_err());
        assert_eq!(glycol_cp(100.0), glycol_cp(223.15));
        assert_eq!(glycol_rho(228.15), g.rho);
        assert_eq!(air_mu(333.4), w.mu);
        assert_eq!(air_k(400.0), air(363.15).unwrap().k);
    }
}
