//! Static variable-speed reciprocating compressor:
//! ṁ = N V_d η_v(π) ρ_suc with the clearance law η_v = 1 - c (π^(1/κ) - 1), π = Pc/Pe;
//! adiabatic discharge h_ad = h_suc + (h_is - h_suc)/η_is(π), h_is at (Pc, s_suc),
//! η_is(π) = η_max - c ln²(π/π_opt);
//! shell loss Q_loss = UA_shell (T_ad - T_surr) taken from the discharge enthalpy.

use crate::fluid::{FluidError, Saturation};
use crate::params::Compressor;

#[derive(Debug, Clone, Copy)]
pub struct CompressorFlow {
    pub m: f64,
    pub eta_v: f64,
    pub eta_is: f64,
    /// Power given to the refrigerant, W.
    pub power: f64,
    pub h_dis_adiabatic: f64,
    pub t_dis_adiabatic: f64,
    pub q_loss: f64,
    /// Discharge enthalpy after the shell loss, J/kg.
    pub h_dis: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum CompressorError {
    Fluid(FluidError),
    /// The pressure ratio leaves no volumetric efficiency (value given).
    NoFlow(f64),
    /// The pressure ratio leaves the isentropic-efficiency fit below its floor (value given).
    NoEfficiency(f64),
    /// Discharge enthalpy at or below the dew line (J/kg): wet compression, not modelled.
    WetDischarge(f64),
}

impl std::fmt::Display for CompressorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompressorError::Fluid(e) => write!(
                f,
                "discharge state beyond the vapour property table, far above any real \
                 compressor's discharge-temperature trip: {e}"
            ),
            CompressorError::NoFlow(eta_v) => write!(
                f,
                "pressure ratio too high for any flow (volumetric efficiency {eta_v:.3})"
            ),
            CompressorError::NoEfficiency(eta_is) => write!(
                f,
                "pressure ratio outside the isentropic-efficiency fit (efficiency {eta_is:.3})"
            ),
            CompressorError::WetDischarge(h) => write!(
                f,
                "discharge at or below the dew line (h = {h:.0} J/kg): wet compression is not \
                 modelled"
            ),
        }
    }
}

impl From<FluidError> for CompressorError {
    fn from(e: FluidError) -> Self {
        CompressorError::Fluid(e)
    }
}

/// The refrigerant at the compressor's cylinder inlet, and the enthalpy that entered the shell.
///
/// A two-phase suction (a flooded evaporator), the stated model: the hermetic shell separates
/// the liquid, which boils off on the motor's heat before the cylinder, so the cylinder takes
/// saturated vapour (`dry_saturated`: ρ_g, h_g, s_g); the mass flow is the cylinder's, the
/// discharge follows from the dry isentrope, and the power, ṁ (h_ad - h_shell), includes the
/// boil-off (1 - x) h_fg. At x = 1 this meets the dry model.
#[derive(Debug, Clone, Copy)]
pub struct Suction {
    pub p: f64,
    pub h: f64,
    pub rho: f64,
    pub s: f64,
    /// Enthalpy entering the shell, J/kg (= h for a superheated suction).
    pub h_shell: f64,
}

impl Suction {
    /// A superheated suction.
    pub fn vapour(p: f64, h: f64, rho: f64, s: f64) -> Self {
        Self {
            p,
            h,
            rho,
            s,
            h_shell: h,
        }
    }

    /// A two-phase suction at enthalpy `h_shell` (see the type's notes).
    pub fn wet(sat: &Saturation, h_shell: f64) -> Self {
        Self {
            p: sat.p,
            h: sat.h_g,
            rho: sat.rho_g,
            s: sat.s_g,
            h_shell,
        }
    }
}

/// Flow and discharge state at speed `n` (rev/s) against condensing pressure `pc`.
pub fn evaluate(
    c: &Compressor,
    n: f64,
    suc: &Suction,
    sat_c: &Saturation,
    t_surr: f64,
) -> Result<CompressorFlow, CompressorError> {
    let pc = sat_c.p;
    let (pe, h_suc, rho_suc, s_suc) = (suc.p, suc.h, suc.rho, suc.s);
    let h_shell = suc.h_shell;
    let pi = pc / pe;
    let eta_v = c.eta_v_factor * (1.0 - c.clearance * (pi.powf(1.0 / c.kappa) - 1.0));
    if eta_v.is_nan() || eta_v <= 0.0 {
        return Err(CompressorError::NoFlow(eta_v));
    }
    let eta_is = c.eta_is_factor * (c.eta_is_max - c.eta_is_curv * (pi / c.pi_opt).ln().powi(2));
    if eta_is.is_nan() || eta_is <= 0.05 {
        return Err(CompressorError::NoEfficiency(eta_is));
    }
    let m = n * c.displacement * eta_v * rho_suc;
    // Near-saturated suction at a high pressure ratio can end the isentropic line in the dome.
    let h_is = if s_suc >= sat_c.s_g {
        sat_c.h_from_s_vapour(s_suc)?
    } else {
        sat_c.h_f + (s_suc - sat_c.s_f) / (sat_c.s_g - sat_c.s_f) * (sat_c.h_g - sat_c.h_f)
    };
    let h_ad = h_suc + (h_is - h_suc) / eta_is;
    if h_ad.is_nan() || h_ad <= sat_c.h_g {
        return Err(CompressorError::WetDischarge(h_ad));
    }
    let t_ad = sat_c.vapour_t(h_ad)?;
    let q_loss = c.ua_shell * (t_ad - t_surr);
    Ok(CompressorFlow {
        m,
        eta_v,
        eta_is,
        power: m * (h_ad - h_shell),
        h_dis_adiabatic: h_ad,
        t_dis_adiabatic: t_ad,
        q_loss,
        h_dis: h_ad - q_loss / m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid;
    use crate::params::Params;

    #[test]
    fn design_point_flow_and_power() {
        // CoolProp 8.0 (R404A): Pe 1.0 bar, 14.65 K superheat: h 351618 J/kg, ρ 5.0331 kg/m³,
        // Δh_is to 18.03 bar 63556 J/kg. By hand: π = 18.03, η_v = 1 - 0.03 (π^(1/1.1) - 1)
        // = 0.6142, ṁ = 36.45 · 37.171e-6 (the calibrated displacement) · 0.6142 · 5.0331
        // = 4.188 g/s; η_is = 0.70 - 0.05 ln²(π/5) = 0.6177, power = ṁ 63556 / η_is = 431.0 W.
        let p = Params::nominal();
        let sat = fluid::saturation(1.0e5).unwrap();
        let h = fluid::h_vapour_from_p_t(1.0e5, sat.t + 14.65).unwrap();
        let v = fluid::vapour(1.0e5, h).unwrap();
        assert!((h - 351618.0).abs() < 300.0, "{h}");
        let suc = Suction::vapour(1.0e5, h, v.rho, v.s);
        let sat_c = fluid::saturation(18.03e5).unwrap();
        let c = evaluate(&p.comp, 36.45, &suc, &sat_c, 298.15).unwrap();
        assert!((c.eta_v - 0.6142).abs() < 0.001, "{}", c.eta_v);
        assert!((c.m - 4.188e-3).abs() < 0.005e-3, "{}", c.m);
        assert!((c.eta_is - 0.6177).abs() < 0.001, "{}", c.eta_is);
        assert!((c.m * 63556.0 / c.eta_is - c.power).abs() < 0.01 * c.power);
        assert!((c.power - 431.0).abs() < 1.0, "{}", c.power);
        // Loss leaves the refrigerant: lower discharge enthalpy, positive loss to 25 °C.
        assert!(c.q_loss > 0.0 && c.h_dis < c.h_dis_adiabatic);
        assert!((c.m * (c.h_dis_adiabatic - c.h_dis) - c.q_loss).abs() < 1e-9);
    }
}
