//! Shared by the model's integration tests.

use gustrig_model::params::BibeamSecondMode;
use gustrig_model::{Bibeam, ModelParams};

/// The bi-beam's second mode at the softest support, from the bi-beam model with the spec's EI.
pub fn second_mode() -> BibeamSecondMode {
    let m = Bibeam {
        ei_n_m2: 0.0544,
        mass_per_length_kg_per_m: 0.120,
        length_m: 0.297,
        socket_mass_kg: 0.2027,
    }
    .modes(2)
    .expect("bi-beam modes");
    BibeamSecondMode {
        frequency_hz: m[1].frequency_hz,
        modal_mass_kg: m[1].modal_mass_kg,
        damping_ratio: 0.02,
    }
}

/// The paper configuration with that mode: the virtual rig's truth (seven modes).
pub fn with_second_mode() -> ModelParams {
    let mut p = ModelParams::duke_hale();
    p.root.second_mode = Some(second_mode());
    p
}
