//! The second-order electromechanical system of a rig, built from first
//! principles (Lagrange), not from the printed matrices of the thesis.
//!
//! Generalised coordinates `q` (vertical displacements in m, body pitch and
//! roll in rad), base inputs `u` (road or shaker displacement under each
//! wheel), and one harvester per strut:
//!
//! ```text
//! M q'' + C q' + K q = K_u u + C_u u' - sum_h G_h s_h i_h
//! L_h i_h' + (R_e + R) i_h = G_h s_h^T q'
//! ```
//!
//! `s_h` picks the strut's extension (body point minus wheel) out of `q`;
//! `G_h` is the transducer gain in V s/m (= N/A): `Bl` for the direct
//! drive, `(1 + n) Bl` for the double-speed drive (coil and magnets move in
//! opposite directions, so the coil-to-magnet speed vanishes for a rigid
//! translation: this replaces eq 4.4/4.6, whose coil speed does not), and
//! `k_e j / r_e = Bl r_g j / r_e` for the indirect drive (eq 4.33).
//! The same `G_h` appears in the force and in the EMF, with opposite
//! signs, so the transducer only takes energy out of the mechanics (the
//! printed eq 3.6/3.7 have the sign the other way). This module owns the
//! matrices; it must not discretise or simulate.

use crate::rig::{Body, Corner, Drive, Harvester, Layout, RigModel};
use nalgebra::{DMatrix, DVector};

/// One strut's harvester: electrical side and its coupling to `q`.
#[derive(Clone, Debug, PartialEq)]
pub struct Transducer {
    /// Corner name ("" for a quarter car, "front", "fl", ...).
    pub corner: &'static str,
    /// Strut extension (body point minus wheel) as a row over `q`.
    pub strut: DVector<f64>,
    /// Transducer gain G in V s/m: EMF = G * strut velocity.
    pub gain_v_s_per_m: f64,
    pub coil_inductance_h: f64,
    pub coil_resistance_ohm: f64,
    pub load_resistance_ohm: f64,
}

impl Transducer {
    pub fn circuit_resistance_ohm(&self) -> f64 {
        self.coil_resistance_ohm + self.load_resistance_ohm
    }
}

/// What a coordinate or corner point is, for naming outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct CornerPoints {
    pub name: &'static str,
    /// Wheel (bottom mass) displacement as a row over `q`.
    pub wheel: DVector<f64>,
    /// Body (top) attachment point displacement as a row over `q`.
    pub body: DVector<f64>,
    /// Index of the base input under this wheel.
    pub input: usize,
    /// Tyre stiffness and damping, for the base (tyre) force output.
    pub tyre_k_n_per_m: f64,
    pub tyre_c_ns_per_m: f64,
}

/// The assembled second-order system.
#[derive(Clone, Debug, PartialEq)]
pub struct Mechanics {
    /// Names of the generalised coordinates.
    pub coordinates: Vec<&'static str>,
    /// Names of the base inputs (one per wheel).
    pub inputs: Vec<&'static str>,
    pub mass: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    /// Input stiffness: generalised force per unit base displacement.
    pub input_stiffness: DMatrix<f64>,
    /// Input damping: generalised force per unit base velocity.
    pub input_damping: DMatrix<f64>,
    pub transducers: Vec<Transducer>,
    pub corners: Vec<CornerPoints>,
    /// Longitudinal position of each input relative to the front axle
    /// (m, positive rearwards), for the road delay `x / V`.
    pub input_offset_m: Vec<f64>,
    /// Every viscous damper, for energy accounting.
    pub dampers: Vec<Damper>,
}

/// A viscous damper across point `p` of `q` and (optionally) a base input.
#[derive(Clone, Debug, PartialEq)]
pub struct Damper {
    pub p: DVector<f64>,
    pub input: Option<usize>,
    pub c_ns_per_m: f64,
}

/// Accumulates M, C, K, C_u, K_u element by element.
struct Assembly {
    n: usize,
    mech: Mechanics,
}

impl Assembly {
    fn new(coordinates: Vec<&'static str>, inputs: Vec<&'static str>) -> Assembly {
        let (n, m) = (coordinates.len(), inputs.len());
        Assembly {
            n,
            mech: Mechanics {
                coordinates,
                mass: DMatrix::zeros(n, n),
                damping: DMatrix::zeros(n, n),
                stiffness: DMatrix::zeros(n, n),
                input_stiffness: DMatrix::zeros(n, m),
                input_damping: DMatrix::zeros(n, m),
                input_offset_m: vec![0.0; m],
                inputs,
                transducers: Vec::new(),
                corners: Vec::new(),
                dampers: Vec::new(),
            },
        }
    }

    fn unit(&self, i: usize) -> DVector<f64> {
        let mut v = DVector::zeros(self.n);
        v[i] = 1.0;
        v
    }

    /// Kinetic energy 1/2 m (p^T q')^2: a mass moving with point p, or an
    /// inerter (equivalent mass) across a strut.
    fn mass_along(&mut self, m_kg: f64, p: &DVector<f64>) {
        self.mech.mass += p * p.transpose() * m_kg;
    }

    /// Spring and damper between point p and the fixed body (no input).
    fn spring_damper(&mut self, k: f64, c: f64, p: &DVector<f64>) {
        self.add_damper(c, p, None);
        self.stiffen(k, c, p);
    }

    fn add_damper(&mut self, c: f64, p: &DVector<f64>, input: Option<usize>) {
        if c != 0.0 {
            self.mech.dampers.push(Damper {
                p: p.clone(),
                input,
                c_ns_per_m: c,
            });
        }
    }

    fn stiffen(&mut self, k: f64, c: f64, p: &DVector<f64>) {
        let pp = p * p.transpose();
        self.mech.stiffness += &pp * k;
        self.mech.damping += pp * c;
    }

    /// Spring and damper between point p and base input `input`:
    /// V = 1/2 k (p^T q - u)^2, so the input force is +k p u.
    fn tyre(&mut self, k: f64, c: f64, p: &DVector<f64>, input: usize) {
        self.add_damper(c, p, Some(input));
        self.stiffen(k, c, p);
        for i in 0..self.n {
            self.mech.input_stiffness[(i, input)] += k * p[i];
            self.mech.input_damping[(i, input)] += c * p[i];
        }
    }
}

/// Build the second-order system of a rig's model.
pub fn assemble(model: &RigModel) -> Mechanics {
    let (drive, h) = (&model.drive, &model.harvester);
    match &model.layout {
        Layout::QuarterCar { corner, m2_kg } => quarter_car(corner, *m2_kg, drive, h),
        Layout::HalfCar { body, front, rear } => half_car(body, front, rear, drive, h),
        Layout::FullCar { body, front, rear } => full_car(body, front, rear, drive, h),
    }
}

fn quarter_car(corner: &Corner, m2_kg: f64, drive: &Drive, h: &Harvester) -> Mechanics {
    let mut asm = Assembly::new(vec!["x1", "x2"], vec!["base"]);
    let (wheel, body) = (asm.unit(0), asm.unit(1));
    asm.mass_along(m2_kg, &body);
    add_corner(&mut asm, "", corner, &wheel, &body, 0, drive, h);
    asm.mech
}

fn half_car(b: &Body, front: &Corner, rear: &Corner, drive: &Drive, h: &Harvester) -> Mechanics {
    let mut asm = Assembly::new(
        vec!["z", "pitch", "x_front", "x_rear"],
        vec!["front", "rear"],
    );
    let (heave, pitch) = (asm.unit(0), asm.unit(1));
    asm.mass_along(b.mass_kg, &heave);
    asm.mass_along(b.pitch_inertia_kg_m2, &pitch);
    // Positive pitch lifts the front: body point = z + a theta (front),
    // z - b theta (rear).
    let body_front = &heave + &pitch * b.front_axle_m;
    let body_rear = &heave - &pitch * b.rear_axle_m;
    let (wf, wr) = (asm.unit(2), asm.unit(3));
    add_corner(&mut asm, "front", front, &wf, &body_front, 0, drive, h);
    add_corner(&mut asm, "rear", rear, &wr, &body_rear, 1, drive, h);
    asm.mech.input_offset_m = vec![0.0, b.front_axle_m + b.rear_axle_m];
    asm.mech
}

fn full_car(b: &Body, front: &Corner, rear: &Corner, drive: &Drive, h: &Harvester) -> Mechanics {
    let coordinates = vec!["z", "pitch", "roll", "x_fl", "x_fr", "x_rl", "x_rr"];
    let mut asm = Assembly::new(coordinates, vec!["fl", "fr", "rl", "rr"]);
    let (heave, pitch, roll) = (asm.unit(0), asm.unit(1), asm.unit(2));
    asm.mass_along(b.mass_kg, &heave);
    asm.mass_along(b.pitch_inertia_kg_m2, &pitch);
    asm.mass_along(b.roll_inertia_kg_m2, &roll);
    // Positive roll lifts the left side.
    let corners = [
        ("fl", front, b.front_axle_m, b.left_track_m),
        ("fr", front, b.front_axle_m, -b.right_track_m),
        ("rl", rear, -b.rear_axle_m, b.left_track_m),
        ("rr", rear, -b.rear_axle_m, -b.right_track_m),
    ];
    for (k, (name, corner, x_m, y_m)) in corners.into_iter().enumerate() {
        let body_point = &heave + &pitch * x_m + &roll * y_m;
        let wheel = asm.unit(3 + k);
        add_corner(&mut asm, name, corner, &wheel, &body_point, k, drive, h);
    }
    let wheelbase = b.front_axle_m + b.rear_axle_m;
    asm.mech.input_offset_m = vec![0.0, 0.0, wheelbase, wheelbase];
    asm.mech
}

/// One corner: wheel mass on its tyre, strut spring and damper, the drive's
/// moving parts and the harvester.
#[allow(clippy::too_many_arguments)]
fn add_corner(
    asm: &mut Assembly,
    name: &'static str,
    corner: &Corner,
    wheel: &DVector<f64>,
    body: &DVector<f64>,
    input: usize,
    drive: &Drive,
    h: &Harvester,
) {
    asm.mass_along(corner.m1_kg, wheel);
    asm.tyre(corner.k1_n_per_m, corner.c1_ns_per_m, wheel, input);
    let strut = body - wheel;
    asm.spring_damper(corner.k2_n_per_m, corner.c2_ns_per_m, &strut);
    let ratio = add_drive(asm, drive, wheel, body, &strut);
    asm.mech.corners.push(CornerPoints {
        name,
        wheel: wheel.clone(),
        body: body.clone(),
        input,
        tyre_k_n_per_m: corner.k1_n_per_m,
        tyre_c_ns_per_m: corner.c1_ns_per_m,
    });
    asm.mech.transducers.push(Transducer {
        corner: name,
        strut,
        gain_v_s_per_m: h.bl_tm * ratio,
        coil_inductance_h: h.coil_inductance_h,
        coil_resistance_ohm: h.coil_resistance_ohm,
        load_resistance_ohm: h.load_resistance_ohm,
    });
}

/// Add the drive's masses and losses; return the coil-to-magnet speed per
/// unit strut speed (times Bl, the transducer gain).
fn add_drive(
    asm: &mut Assembly,
    drive: &Drive,
    wheel: &DVector<f64>,
    body: &DVector<f64>,
    strut: &DVector<f64>,
) -> f64 {
    match *drive {
        Drive::Direct {
            magnet_mass_kg,
            coil_mass_kg,
            mechanical_damping_ns_per_m,
        } => {
            // Eq 4.10: magnets ride on the wheel, the coil on the body.
            asm.mass_along(magnet_mass_kg, wheel);
            asm.mass_along(coil_mass_kg, body);
            asm.spring_damper(0.0, mechanical_damping_ns_per_m, strut);
            1.0
        }
        Drive::DoubleSpeed {
            magnet_mass_kg,
            coil_mass_kg,
            pinion_mass_kg,
            pinion_inertia_kg_m2,
            pinion_radius_m,
            amplification,
            mechanical_damping_ns_per_m,
        } => {
            // Section 4.2: pinions on the body mesh with a magnet rack (on
            // the wheel) and a coil rack. The coil moves with the body plus
            // n times the strut extension, so its absolute velocity is
            // x2' + n (x2' - x1') (a rigid translation moves it with the
            // body) and its speed relative to the magnets is (1 + n) times
            // the strut speed. Two pinions turn at strut speed / r (eq 4.5).
            asm.mass_along(magnet_mass_kg, wheel);
            asm.mass_along(pinion_mass_kg, body);
            let coil = body + strut * amplification;
            asm.mass_along(coil_mass_kg, &coil);
            let pinions = 2.0 * pinion_inertia_kg_m2 / (pinion_radius_m * pinion_radius_m);
            asm.mass_along(pinions, strut);
            asm.spring_damper(0.0, mechanical_damping_ns_per_m, strut);
            1.0 + amplification
        }
        Drive::Indirect {
            gear_ratio,
            rotor_radius_m,
            equivalent_radius_m,
            equivalent_mass_kg,
            loss_damping_ns_per_m,
        } => {
            // Eq 4.17: the mechanism's equivalent mass m_s and loss damping
            // c_L act across the strut (an inerter and a damper); the
            // generator turns at j v / r_e (eq 4.23) with EMF k_e omega_g
            // (eq 4.28), k_e = Bl r_g (eq 4.29).
            asm.mass_along(equivalent_mass_kg, strut);
            asm.spring_damper(0.0, loss_damping_ns_per_m, strut);
            gear_ratio * rotor_radius_m / equivalent_radius_m
        }
    }
}

impl Mechanics {
    pub fn dof(&self) -> usize {
        self.coordinates.len()
    }

    /// Total mechanical energy 1/2 q'^T M q' + 1/2 q^T K q with the base at
    /// rest at zero (used by the passivity tests).
    pub fn energy_j(&self, q: &DVector<f64>, qd: &DVector<f64>) -> f64 {
        0.5 * (qd.dot(&(&self.mass * qd)) + q.dot(&(&self.stiffness * q)))
    }
}
