//! The stages from two images to the result, on the built-in sample, through the library's
//! entry point.

use surfgrasp::localisation::NotFound;
use surfgrasp::{LocateParams, Locator, Outcome, TargetModel};
use surfgrasp_synth::stereo_sample::paper_sample;

#[test]
fn the_second_look_runs_only_when_wanted_and_allowed() {
    let s = paper_sample().unwrap();
    let p = LocateParams::default();
    let locate = |model: &TargetModel, params: &LocateParams| {
        let locator = Locator::new(model.clone(), s.rig.clone(), params.clone()).unwrap();
        locator.locate(&s.left, &s.right).unwrap()
    };
    // Found at the native resolution: no retry, and the result is the native pass's own.
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let found = locate(&model, &p);
    let f = found.found().expect("the sample is found");
    assert!(!found.upsampled_tried() && !found.upsampled);
    assert!((f.camera_xyz - s.truth_camera_xyz).norm() < 2e-3);
    // The rig's robot section gives the robot frame.
    let robot = f.robot_xyz.expect("the sample's rig has a robot transform");
    assert!((robot - s.truth_robot_xyz).norm() < 2e-3);
    // Absent (the mirrored texture): the retry runs, finds nothing, and says so.
    let absent = TargetModel::build(&s.target.mirrored(), &model.params, "m").unwrap();
    let miss = locate(&absent, &p);
    assert!(miss.found().is_none() && miss.upsampled_tried() && !miss.upsampled);
    let why = miss.localisation.not_found().unwrap();
    assert!(matches!(why, NotFound::NorUpsampled { .. }), "{why}");
    assert!(
        why.to_string().contains("; on the images upsampled 2x: "),
        "{why}"
    );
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
        let r = locate(&absent, &q);
        assert!(r.found().is_none() && !r.upsampled_tried());
        let Outcome::NotFound(why) = r.outcome() else {
            panic!("the mirrored target was found");
        };
        let skipped = matches!(why, NotFound::TooLargeForSecondLook { .. });
        assert_eq!(skipped, q.upsampled_retry, "{why}");
        assert!(!why.to_string().contains("upsampled 2x:"), "{why}");
        assert_eq!(
            why.to_string().contains("no second look"),
            q.upsampled_retry
        );
    }
}

#[test]
fn images_of_another_size_than_the_rig_are_an_error_naming_both() {
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let locator = Locator::new(model, s.rig.clone(), LocateParams::default())
        .unwrap()
        .with_rig_name("rig.yaml");
    let e = locator.locate(&s.target, &s.right).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, surfgrasp::Error::NotCalibratedSize { .. }),
        "{text}"
    );
    assert!(
        text.contains("left image") && text.contains("rig.yaml"),
        "{text}"
    );
}

#[test]
fn settings_no_localisation_can_use_are_refused() {
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let bad = LocateParams {
        max_epipolar_px: -1.0,
        ..LocateParams::default()
    };
    let e = Locator::new(model, s.rig.clone(), bad).unwrap_err();
    assert!(
        e.to_string()
            .contains("max_epipolar_px must be a positive number of pixels"),
        "{e}"
    );
}

/// A robot application shares one locator between threads (a camera thread per rig, a
/// pool of workers): every type of the entry point is `Send + Sync`, and four threads that
/// locate at once get what one thread gets.
#[test]
fn the_locator_is_shared_between_threads() {
    fn shareable<T: Send + Sync>() {}
    shareable::<Locator>();
    shareable::<surfgrasp::Frame>();
    shareable::<surfgrasp::Error>();
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let locator = Locator::new(model, s.rig.clone(), LocateParams::default()).unwrap();
    let alone = locator.locate(&s.left, &s.right).unwrap();
    let want = alone.found().expect("the sample is found").camera_xyz;
    std::thread::scope(|scope| {
        let runs: Vec<_> = (0..4)
            .map(|_| scope.spawn(|| locator.locate(&s.left, &s.right).unwrap()))
            .collect();
        for r in runs {
            let got = r.join().unwrap();
            assert_eq!(got.found().expect("found in every thread").camera_xyz, want);
        }
    });
}
