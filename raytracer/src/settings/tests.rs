use super::*;

fn settings() -> RenderSettings {
    RenderSettings { width: 4, height: 3, spp: 1, max_depth: 2, seed: 0, frame: 0 }
}

#[test]
fn zero_sizes_are_rejected() {
    assert!(settings().validate().is_ok());
    for s in [
        RenderSettings { width: 0, ..settings() },
        RenderSettings { height: 0, ..settings() },
        RenderSettings { spp: 0, ..settings() },
    ] {
        let err = s.validate().unwrap_err();
        assert!(matches!(err, RenderError::InvalidSettings { .. }), "{err}");
    }
    let msg = RenderSettings { width: 0, ..settings() }.validate().unwrap_err().to_string();
    assert!(msg.contains("width"), "{msg}");
}
