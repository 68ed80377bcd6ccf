//! The indirect drive's `[drive]` table (thesis section 4.3, Table 4.3):
//! gearing, the equivalent mass of eq 4.18 and the loss damping from the
//! energy balance of eq 4.19. Part of the schema; reads through `Reader`.

use super::RigError;
use super::reader::{Number, Reader};
use super::schema::{
    ADDED_MASS, Coupling, DAMPING, EFFICIENCIES, EFFICIENCY, MASS_COMPONENTS, RADIUS, RATIO,
    conflict,
};
use crate::rig::{Drive, Harvester};

/// The gearing that maps strut motion to generator rotation.
#[derive(Clone, Copy, Debug)]
struct Gearing {
    /// j
    gear_ratio: f64,
    /// r_g
    rotor_radius_m: f64,
    /// r_e
    equivalent_radius_m: f64,
}

pub(super) fn read(
    table: &mut Reader<'_>,
    coupling: Coupling,
) -> Result<(Drive, Harvester), RigError> {
    let gearing = Gearing {
        gear_ratio: table.required("gear_ratio", RATIO)?,
        rotor_radius_m: table.required("rotor_radius_m", RADIUS)?,
        equivalent_radius_m: table.required("equivalent_radius_m", RADIUS)?,
    };
    let mut harvester = coupling.harvester;
    if let Some(k_e) = coupling.generator_constant {
        // k_e = bl_tm * r_g (the EMF per rotor speed).
        harvester.bl_tm = k_e / gearing.rotor_radius_m;
    }
    let drive = Drive::Indirect {
        gear_ratio: gearing.gear_ratio,
        rotor_radius_m: gearing.rotor_radius_m,
        equivalent_radius_m: gearing.equivalent_radius_m,
        equivalent_mass_kg: equivalent_mass(table, &gearing)?,
        loss_damping_ns_per_m: loss_damping(table, &gearing, &harvester)?,
    };
    Ok((drive, harvester))
}

/// `equivalent_mass_kg`, or thesis eq 4.18 from its components (each
/// default 0).
fn equivalent_mass(table: &mut Reader<'_>, gearing: &Gearing) -> Result<f64, RigError> {
    let given = table.number("equivalent_mass_kg", ADDED_MASS)?;
    let mut parts = Vec::with_capacity(MASS_COMPONENTS.len());
    for (key, rule) in MASS_COMPONENTS {
        parts.push(table.number(key, *rule)?);
    }
    match (given, parts.iter().flatten().next()) {
        (Some(m), None) => Ok(m.value),
        (Some(m), Some(_)) if m.origin.is_override() => Ok(m.value),
        (Some(m), Some(part)) => Err(conflict(
            &m,
            part,
            "give equivalent_mass_kg or its components (eq 4.18), not both",
        )),
        (None, _) => {
            let values: Vec<f64> = parts
                .iter()
                .map(|p| p.as_ref().map_or(0.0, |n| n.value))
                .collect();
            Ok(eq_4_18(&values, gearing))
        }
    }
}

/// m_s = m_tp + (J_FW + J_am + J_pcr + 4 (J_P + m_P r_P^2)) / r_e^2
///       + (J_g + J_s) j^2 / r_e^2,
/// with `parts` in the order of `MASS_COMPONENTS`.
fn eq_4_18(parts: &[f64], gearing: &Gearing) -> f64 {
    let [m_tp, j_fw, j_am, j_pcr, j_p, m_p, r_p, j_g, j_s] = parts else {
        unreachable!("MASS_COMPONENTS has nine entries")
    };
    let r_e2 = gearing.equivalent_radius_m.powi(2);
    let j2 = gearing.gear_ratio.powi(2);
    m_tp + (j_fw + j_am + j_pcr + 4.0 * (j_p + m_p * r_p * r_p)) / r_e2 + (j_g + j_s) * j2 / r_e2
}

/// `loss_damping_ns_per_m`, or from the three efficiencies: the mechanism
/// passes eta = eta_tp eta_gb eta_g of the input power to the load (eq 4.19),
/// so with the electrical damping c_e = G^2 / (R_coil + R_load),
/// G = bl r_g j / r_e, the loss is c_L = c_e (1 / eta - 1).
fn loss_damping(
    table: &mut Reader<'_>,
    gearing: &Gearing,
    harvester: &Harvester,
) -> Result<f64, RigError> {
    let given = table.number("loss_damping_ns_per_m", DAMPING)?;
    let mut etas: Vec<Option<Number<'_>>> = Vec::with_capacity(EFFICIENCIES.len());
    for key in EFFICIENCIES {
        etas.push(table.number(key, EFFICIENCY)?);
    }
    let Some(first) = etas.iter().flatten().next() else {
        return Ok(given.map_or(0.0, |c| c.value));
    };
    match given {
        Some(c) if c.origin.is_override() => return Ok(c.value),
        Some(c) => {
            let rule = "give loss_damping_ns_per_m or the efficiencies, not both";
            return Err(conflict(&c, first, rule));
        }
        None => {}
    }
    if let Some((missing, _)) = EFFICIENCIES.iter().zip(&etas).find(|(_, n)| n.is_none()) {
        return Err(RigError::Requires {
            origin: first.origin.clone(),
            key: first.key.clone(),
            needs: table.dotted(missing),
            rule: "give all three efficiencies or none",
        });
    }
    let eta: f64 = etas.iter().flatten().map(|n| n.value).product();
    let g =
        harvester.bl_tm * gearing.rotor_radius_m * gearing.gear_ratio / gearing.equivalent_radius_m;
    let c_e = g * g / (harvester.coil_resistance_ohm + harvester.load_resistance_ohm);
    Ok(c_e * (1.0 / eta - 1.0))
}
