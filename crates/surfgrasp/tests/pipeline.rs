//! The stages from two images to the result, on the built-in sample.

use surfgrasp::localisation::LocateParams;
use surfgrasp::model::TargetModel;
use surfgrasp::pipeline::locate_pair;
use surfgrasp_synth::stereo_sample::paper_sample;

#[test]
fn the_second_look_runs_only_when_wanted_and_allowed() {
    let s = paper_sample().unwrap();
    let p = LocateParams::default();
    let pair = |model: &TargetModel, params: &LocateParams| {
        locate_pair(model, [&s.left, &s.right], ["l", "r"], &s.rig, None, params).unwrap()
    };
    // Found at the native resolution: no retry, and the result is `locate`'s own.
    let model = TargetModel::build(&s.target, &surfgrasp_surf::SurfParams::default(), "t").unwrap();
    let found = pair(&model, &p);
    assert!(found.localisation.found && !found.upsampled_tried() && !found.upsampled);
    assert!(found.timing.upsampled_retry.is_none());
    let truth = s.truth_camera_xyz;
    assert!((found.localisation.camera_xyz.unwrap() - truth).norm() < 2e-3);
    // Absent (the mirrored texture): the retry runs, finds nothing, and says so.
    let absent = TargetModel::build(&s.target.mirrored(), &model.params, "m").unwrap();
    let miss = pair(&absent, &p);
    assert!(!miss.localisation.found && miss.upsampled_tried() && !miss.upsampled);
    assert!(miss.timing.upsampled_retry.is_some());
    let why = miss.localisation.reason.unwrap();
    assert!(why.contains("; on the images upsampled 2x: "), "{why}");
    // Turned off, or images above the size limit: no retry.
    for q in [
        LocateParams {
            upsampled_retry: false,
            ..p.clone()
        },
        LocateParams {
            upsampled_retry_max_pixels: 640 * 480 - 1,
            ..p.clone()
        },
    ] {
        let r = pair(&absent, &q);
        assert!(!r.localisation.found && !r.upsampled_tried());
        assert!(r.timing.upsampled_retry.is_none());
        let why = r.localisation.reason.unwrap();
        assert!(!why.contains("upsampled 2x:"), "{why}");
        assert_eq!(why.contains("no second look"), q.upsampled_retry, "{why}");
    }
}
