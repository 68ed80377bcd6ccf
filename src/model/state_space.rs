//! First-order (state-space) form of the rig and its named outputs.
//!
//! State `x = [q; v; i]` where `v = q' - E u`, `E = M^-1 C_u`: shifting the
//! velocity by the input removes the base-velocity term from the state
//! equation, so the input is the base displacement alone and a piecewise
//! linear input is integrated exactly by the first-order hold. Currents of
//! coils with zero inductance are algebraic and folded into the damping.
//! Outputs are `y = C x + D u + D1 u' + D2 u''` (the derivative terms carry
//! the tyre damper into wheel accelerations and the base acceleration).
//! This module owns the realisation; it must not discretise.

use super::ModelError;
use super::mechanics::Mechanics;
use nalgebra::{DMatrix, DVector};

/// A named output of the model.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputDef {
    /// Column name, quantity plus unit plus corner: `voltage_v`,
    /// `top_acceleration_m_per_s2`, `voltage_v_fl`.
    pub name: String,
    /// Quantity as channels name it: `voltage`, `top_acceleration`, ...
    pub quantity: &'static str,
    /// SI unit: `V`, `m/s^2`, ...
    pub unit: &'static str,
    /// Index of the harvester (corner) this output belongs to.
    pub harvester: Option<usize>,
}

impl OutputDef {
    /// Whether a channel of `quantity` on harvester `harvester` measures
    /// this output (outputs of no harvester, such as the body's, match
    /// any).
    pub fn measures(&self, quantity: &str, harvester: usize) -> bool {
        self.quantity == quantity && self.harvester.is_none_or(|h| h == harvester)
    }
}

/// Continuous-time realisation with named outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub d1: DMatrix<f64>,
    pub d2: DMatrix<f64>,
    pub outputs: Vec<OutputDef>,
    /// Load resistance of each harvester (power = voltage^2 / R).
    pub load_resistance_ohm: Vec<f64>,
    /// Longitudinal offset of each input behind the front axle (m).
    pub input_offset_m: Vec<f64>,
    pub input_names: Vec<&'static str>,
    /// Corner names, one per harvester ("" for a quarter car).
    pub corner_names: Vec<&'static str>,
}

/// A linear functional over (q, q', q'', i, u, u', u'') before it is
/// expressed in the state.
struct Functional {
    q: DVector<f64>,
    qd: DVector<f64>,
    qdd: DVector<f64>,
    i: DVector<f64>,
    u: DVector<f64>,
    ud: DVector<f64>,
    udd: DVector<f64>,
}

impl Functional {
    fn zero(n: usize, h: usize, m: usize) -> Functional {
        Functional {
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            i: DVector::zeros(h),
            u: DVector::zeros(m),
            ud: DVector::zeros(m),
            udd: DVector::zeros(m),
        }
    }
}

/// Pieces of the realisation shared by state and output equations.
struct Parts<'a> {
    mech: &'a Mechanics,
    m_inv: DMatrix<f64>,
    /// Damping including algebraic (zero-inductance) coils.
    c_eff: DMatrix<f64>,
    /// E = M^-1 C_u.
    e: DMatrix<f64>,
    /// Harvesters with a current state, and their state index.
    dynamic: Vec<usize>,
}

impl StateSpace {
    pub fn from_mechanics(mech: &Mechanics) -> Result<StateSpace, ModelError> {
        let parts = Parts::new(mech)?;
        let (a, b) = parts.state_equation();
        let mut ss = StateSpace {
            a,
            b,
            c: DMatrix::zeros(0, 0),
            d: DMatrix::zeros(0, 0),
            d1: DMatrix::zeros(0, 0),
            d2: DMatrix::zeros(0, 0),
            outputs: Vec::new(),
            load_resistance_ohm: mech
                .transducers
                .iter()
                .map(|t| t.load_resistance_ohm)
                .collect(),
            input_offset_m: mech.input_offset_m.clone(),
            input_names: mech.inputs.clone(),
            corner_names: mech.corners.iter().map(|c| c.name).collect(),
        };
        let functionals = output_functionals(mech);
        let rows: Vec<_> = functionals.iter().map(|(_, f)| parts.express(f)).collect();
        let p = rows.len();
        let (nx, m) = (ss.a.nrows(), ss.b.ncols());
        ss.c = DMatrix::zeros(p, nx);
        ss.d = DMatrix::zeros(p, m);
        ss.d1 = DMatrix::zeros(p, m);
        ss.d2 = DMatrix::zeros(p, m);
        for (r, (c, d, d1, d2)) in rows.into_iter().enumerate() {
            ss.c.set_row(r, &c.transpose());
            ss.d.set_row(r, &d.transpose());
            ss.d1.set_row(r, &d1.transpose());
            ss.d2.set_row(r, &d2.transpose());
        }
        ss.outputs = functionals.into_iter().map(|(o, _)| o).collect();
        Ok(ss)
    }

    /// The first infinite or NaN entry of the realisation, named as
    /// `A[row, col]` (None when every entry is finite).
    pub fn non_finite_entry(&self) -> Option<String> {
        let named = [
            ("A", &self.a),
            ("B", &self.b),
            ("C", &self.c),
            ("D", &self.d),
            ("D1", &self.d1),
            ("D2", &self.d2),
        ];
        named.iter().find_map(|(name, m)| {
            let k = m.iter().position(|v| !v.is_finite())?;
            // nalgebra stores columns one after the other.
            let (r, c) = (k % m.nrows(), k / m.nrows());
            Some(format!("{name}[{r}, {c}] = {}", m[(r, c)]))
        })
    }

    pub fn states(&self) -> usize {
        self.a.nrows()
    }

    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o.name == name)
    }

    /// Index of the voltage output of harvester `h`.
    pub fn voltage_index(&self, h: usize) -> usize {
        self.outputs
            .iter()
            .position(|o| o.quantity == "voltage" && o.harvester == Some(h))
            .expect("every harvester has a voltage output")
    }

    pub fn harvesters(&self) -> usize {
        self.load_resistance_ohm.len()
    }
}

impl<'a> Parts<'a> {
    fn new(mech: &'a Mechanics) -> Result<Parts<'a>, ModelError> {
        let m_inv = mech
            .mass
            .clone()
            .try_inverse()
            .ok_or(ModelError::SingularMass)?;
        let mut c_eff = mech.damping.clone();
        let mut dynamic = Vec::new();
        for (k, t) in mech.transducers.iter().enumerate() {
            if t.coil_inductance_h > 0.0 {
                dynamic.push(k);
            } else {
                let g = t.gain_v_s_per_m;
                c_eff += &t.strut * t.strut.transpose() * (g * g / t.circuit_resistance_ohm());
            }
        }
        let e = &m_inv * &mech.input_damping;
        Ok(Parts {
            mech,
            m_inv,
            c_eff,
            e,
            dynamic,
        })
    }

    fn n(&self) -> usize {
        self.mech.dof()
    }

    /// Force matrix of the dynamic coils: column j = G_j s_j.
    fn coupling(&self) -> DMatrix<f64> {
        let mut h = DMatrix::zeros(self.n(), self.dynamic.len());
        for (j, &k) in self.dynamic.iter().enumerate() {
            let t = &self.mech.transducers[k];
            h.set_column(j, &(&t.strut * t.gain_v_s_per_m));
        }
        h
    }

    fn state_equation(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, nh, m) = (self.n(), self.dynamic.len(), self.mech.inputs.len());
        let nx = 2 * n + nh;
        let mut a = DMatrix::zeros(nx, nx);
        let mut b = DMatrix::zeros(nx, m);
        let hc = self.coupling();
        let mk = &self.m_inv * &self.mech.stiffness;
        let mc = &self.m_inv * &self.c_eff;
        // q' = v + E u
        a.view_mut((0, n), (n, n)).fill_with_identity();
        b.view_mut((0, 0), (n, m)).copy_from(&self.e);
        // v' = M^-1 (-K q - C (v + E u) + K_u u - H i)
        a.view_mut((n, 0), (n, n)).copy_from(&(-&mk));
        a.view_mut((n, n), (n, n)).copy_from(&(-&mc));
        a.view_mut((n, 2 * n), (n, nh))
            .copy_from(&(-(&self.m_inv * &hc)));
        let bv = &self.m_inv * &self.mech.input_stiffness - &mc * &self.e;
        b.view_mut((n, 0), (n, m)).copy_from(&bv);
        // L i' = G s^T (v + E u) - (R_e + R) i
        for (j, &k) in self.dynamic.iter().enumerate() {
            let t = &self.mech.transducers[k];
            let row = 2 * n + j;
            let g_over_l = t.gain_v_s_per_m / t.coil_inductance_h;
            for c in 0..n {
                a[(row, n + c)] = g_over_l * t.strut[c];
            }
            a[(row, row)] = -t.circuit_resistance_ohm() / t.coil_inductance_h;
            let bi = t.strut.transpose() * &self.e * g_over_l;
            b.set_row(row, &bi);
        }
        (a, b)
    }

    /// Express a functional as rows (C, D, D1, D2) over the state.
    fn express(&self, f: &Functional) -> (DVector<f64>, DVector<f64>, DVector<f64>, DVector<f64>) {
        let n = self.n();
        let (mut q, mut qd, mut u, mut ud) = (f.q.clone(), f.qd.clone(), f.u.clone(), f.ud.clone());
        let mut i_dyn = DVector::zeros(self.dynamic.len());
        for (k, t) in self.mech.transducers.iter().enumerate() {
            match self.dynamic.iter().position(|&d| d == k) {
                Some(j) => i_dyn[j] += f.i[k],
                // Algebraic current: i = G s^T q' / (R_e + R).
                None => qd += &t.strut * (f.i[k] * t.gain_v_s_per_m / t.circuit_resistance_ohm()),
            }
        }
        // q'' = M^-1 (-K q - C q' - H i + K_u u + C_u u')
        let w = self.m_inv.transpose() * &f.qdd;
        q -= self.mech.stiffness.transpose() * &w;
        qd -= self.c_eff.transpose() * &w;
        i_dyn -= self.coupling().transpose() * &w;
        u += self.mech.input_stiffness.transpose() * &w;
        ud += self.mech.input_damping.transpose() * &w;
        // q' = v + E u
        u += self.e.transpose() * &qd;
        let mut c = DVector::zeros(2 * n + self.dynamic.len());
        c.rows_mut(0, n).copy_from(&q);
        c.rows_mut(n, n).copy_from(&qd);
        c.rows_mut(2 * n, self.dynamic.len()).copy_from(&i_dyn);
        (c, u, ud, f.udd.clone())
    }
}

/// The outputs every rig has, in column order: per harvester the
/// electrical and strut quantities, then the points of each corner, then
/// the body's rigid-body coordinates.
fn output_functionals(mech: &Mechanics) -> Vec<(OutputDef, Functional)> {
    let (n, h, m) = (mech.dof(), mech.transducers.len(), mech.inputs.len());
    let several = h > 1;
    let mut out = Vec::new();
    let mut push =
        |quantity: &'static str, unit: &'static str, harvester: Option<usize>, f: Functional| {
            let suffix = unit_suffix(unit);
            let name = match harvester {
                Some(k) if several => format!("{quantity}_{suffix}_{}", mech.corners[k].name),
                _ => format!("{quantity}_{suffix}"),
            };
            out.push((
                OutputDef {
                    name,
                    quantity,
                    unit,
                    harvester,
                },
                f,
            ));
        };
    for (k, t) in mech.transducers.iter().enumerate() {
        let corner = &mech.corners[k];
        let base = Functional::zero(n, h, m);
        let mut f = Functional::zero(n, h, m);
        f.i[k] = t.load_resistance_ohm;
        push("voltage", "V", Some(k), f);
        let mut f = Functional::zero(n, h, m);
        f.i[k] = 1.0;
        push("current", "A", Some(k), f);
        let mut f = Functional::zero(n, h, m);
        f.i[k] = t.gain_v_s_per_m;
        push("force", "N", Some(k), f);
        push(
            "relative_displacement",
            "m",
            Some(k),
            Functional {
                q: t.strut.clone(),
                ..base
            },
        );
        let base = Functional::zero(n, h, m);
        push(
            "relative_velocity",
            "m/s",
            Some(k),
            Functional {
                qd: t.strut.clone(),
                ..base
            },
        );
        let base = Functional::zero(n, h, m);
        push(
            "top_displacement",
            "m",
            Some(k),
            Functional {
                q: corner.body.clone(),
                ..base
            },
        );
        let base = Functional::zero(n, h, m);
        push(
            "top_acceleration",
            "m/s^2",
            Some(k),
            Functional {
                qdd: corner.body.clone(),
                ..base
            },
        );
        let base = Functional::zero(n, h, m);
        push(
            "bottom_displacement",
            "m",
            Some(k),
            Functional {
                q: corner.wheel.clone(),
                ..base
            },
        );
        let base = Functional::zero(n, h, m);
        push(
            "bottom_acceleration",
            "m/s^2",
            Some(k),
            Functional {
                qdd: corner.wheel.clone(),
                ..base
            },
        );
        let mut f = Functional::zero(n, h, m);
        f.u[corner.input] = 1.0;
        push("base_displacement", "m", Some(k), f);
        let mut f = Functional::zero(n, h, m);
        f.udd[corner.input] = 1.0;
        push("base_acceleration", "m/s^2", Some(k), f);
        // The force the base exerts on the wheel through the tyre.
        let mut f = Functional::zero(n, h, m);
        f.u[corner.input] = corner.tyre_k_n_per_m;
        f.ud[corner.input] = corner.tyre_c_ns_per_m;
        f.q = -&corner.wheel * corner.tyre_k_n_per_m;
        f.qd = -&corner.wheel * corner.tyre_c_ns_per_m;
        push("base_force", "N", Some(k), f);
    }
    // Rigid-body coordinates of a vehicle body.
    for (c, name) in mech.coordinates.iter().enumerate() {
        let (quantity, acc, unit, acc_unit): (
            &'static str,
            &'static str,
            &'static str,
            &'static str,
        ) = match *name {
            "z" => ("body_displacement", "body_acceleration", "m", "m/s^2"),
            "pitch" => ("pitch", "pitch_acceleration", "rad", "rad/s^2"),
            "roll" => ("roll", "roll_acceleration", "rad", "rad/s^2"),
            _ => continue,
        };
        let mut f = Functional::zero(n, h, m);
        f.q[c] = 1.0;
        push(quantity, unit, None, f);
        let mut f = Functional::zero(n, h, m);
        f.qdd[c] = 1.0;
        push(acc, acc_unit, None, f);
    }
    out
}

/// Unit as it appears in a column name: `m/s^2` -> `m_per_s2`.
pub fn unit_suffix(unit: &str) -> String {
    unit.replace("/s^2", "_per_s2")
        .replace("/s", "_per_s")
        .to_lowercase()
}
