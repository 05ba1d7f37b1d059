//! The project's built-in iRonCub-Mk3 description gives the same dynamics as the public URDF.

use crate::common;

use common::*;
use jc_dynamics::{Data, Model, centroidal_momentum_matrix, crba};

#[test]
fn builtin_model_has_the_reference_dynamics() {
    let reference = reference_model();
    let builtin =
        Model::from_robot(jc_design::Workbench::builtin().base()).expect("built-in model builds");
    assert_eq!(builtin.joint_names, reference.joint_names);
    let (mut d_ref, mut d_builtin) = (Data::new(&reference), Data::new(&builtin));
    let mut rng = rng(12);
    let mut worst: f64 = 0.0;
    for _ in 0..3 {
        let q = random_q(&reference, &mut rng, 5.0);
        crba(&reference, &mut d_ref, q.as_slice()).unwrap();
        crba(&builtin, &mut d_builtin, q.as_slice()).unwrap();
        // The built-in file restates the URDF's numbers: 1e-9 relative allows for their decimal rounding.
        let e = rel_err(
            d_builtin.mass_matrix.as_slice(),
            d_ref.mass_matrix.as_slice(),
        );
        worst = worst.max(e);
        assert!(e < 1e-9, "mass matrix differs by {e:e}");
        centroidal_momentum_matrix(&reference, &mut d_ref, q.as_slice()).unwrap();
        centroidal_momentum_matrix(&builtin, &mut d_builtin, q.as_slice()).unwrap();
        let e = rel_err(
            d_builtin.centroidal_matrix.as_slice(),
            d_ref.centroidal_matrix.as_slice(),
        );
        worst = worst.max(e);
        assert!(e < 1e-9, "A_G differs by {e:e}");
    }
    eprintln!("built-in vs URDF: worst relative difference {worst:e}");
}
