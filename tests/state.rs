//! A saved state round-trips exactly through its file and restores the particles and every pair's
//! history (bridges, tangential springs). (Bit-exact continuation also needs the last forces; that is a
//! checkpoint (`tests/resume.rs`), not this stage hand-off.)

use agglo::engine::World;
use agglo::io::state::{read_state, write_state};
use agglo::validate::scenes::wet_params;
use agglo::validate::wet;

fn bits(w: &World) -> Vec<u64> {
    let p = &w.particles;
    p.pos_m
        .iter()
        .chain(&p.vel_m_s)
        .chain(&p.omega_rad_s)
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect()
}

#[test]
fn a_saved_wet_state_round_trips_and_restores_its_pairs() {
    let params = wet_params(37.12, 1.0);
    let mut original = wet::wet_ball(300, 0.003, &params);
    original.run(500);
    let ids: Vec<u64> = (0..original.particles.len() as u64)
        .map(|k| 1000 + k)
        .collect();
    let state = original.snapshot(&ids);
    assert!(state.pairs.iter().any(|p| p.bridge_volume_m3 > 0.0));
    assert!(
        state
            .pairs
            .iter()
            .any(|p| p.tangential_m.iter().any(|&c| c != 0.0))
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.json");
    write_state(&path, &state).unwrap();
    let read = read_state(&path).unwrap();
    assert!(read == state, "the state did not round-trip exactly");
    assert_eq!(read.particles[0].id, 1000);

    let mut restored = World::new(&params, &read.specs(), &[]).unwrap();
    let n = restored.restore_pairs(&read.pairs);
    assert_eq!(n, state.pairs.len());
    assert_eq!(restored.bridge_count(), original.bridge_count());
    assert!(bits(&restored) == bits(&original));
    let again = restored.snapshot(&ids);
    assert_eq!(again.pairs.len(), state.pairs.len());
    for (a, b) in again.pairs.iter().zip(&state.pairs) {
        assert_eq!(
            (a.i, a.j, a.bridge_volume_m3),
            (b.i, b.j, b.bridge_volume_m3)
        );
        // The springs are restored (a sliding one is re-capped with the restored velocities, so its
        // bits may move).
        let norm = |t: &[f64; 3]| t.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert_eq!(norm(&a.tangential_m) > 0.0, norm(&b.tangential_m) > 0.0);
    }
}

#[test]
fn a_truncated_state_file_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.json");
    std::fs::write(&path, "{\"particles\": [").unwrap();
    let err = read_state(&path).unwrap_err().to_string();
    assert!(
        err.contains("state.json") && err.contains("not a valid state"),
        "{err}"
    );
}
