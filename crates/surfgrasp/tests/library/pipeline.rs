//! The stages from two images to the result, on the built-in sample, through the library's
//! entry point.

use surfgrasp::localisation::NotFound;
use surfgrasp::{GrayImage, LocateParams, Locator, Outcome, TargetModel};
use surfgrasp_synth::stereo_sample::{paper_sample, StereoSample};

/// The built-in sample, and a locator of its target and rig with the default settings.
fn sample_locator() -> (StereoSample, Locator) {
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let locator = Locator::new(model, s.rig.clone(), LocateParams::default()).unwrap();
    (s, locator)
}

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

/// Pairs handed over one at a time to a `Stream` give the frames `Locator::stream` gives
/// for the same pairs: the same tracked flags and results; each stream has its own memory.
#[test]
fn pairs_handed_over_one_at_a_time_are_the_streams_frames() {
    use std::sync::Arc;
    use surfgrasp::{StereoPair, Stream};
    let (s, locator) = sample_locator();
    let (empty_l, empty_r) = (s.left.mirrored(), s.right.mirrored());
    let images = |f: bool| match f {
        true => (&s.left, &s.right),
        false => (&empty_l, &empty_r),
    };
    let with_target = [true, true, false, true, true];
    let pairs = with_target.iter().map(|&f| {
        let (l, r) = images(f);
        Ok(StereoPair::new(
            l.clone(),
            r.clone(),
            ["l".into(), "r".into()],
        ))
    });
    let whole: Vec<_> = locator.stream(pairs).map(|f| f.unwrap()).collect();
    let shared = Arc::new(locator);
    let mut one = Stream::new(Arc::clone(&shared));
    let mut other = Stream::new(&*shared);
    for (i, &f) in with_target.iter().enumerate() {
        let (l, r) = images(f);
        let frame = one.locate([l, r], ["l", "r"]).unwrap();
        assert_eq!(frame.tracked, whole[i].tracked, "frame {i}");
        let (a, b) = (frame.found(), whole[i].found());
        assert_eq!(
            a.map(|x| x.camera_xyz),
            b.map(|x| x.camera_xyz),
            "frame {i}"
        );
    }
    assert!(whole.iter().any(|f| f.tracked));
    // The other stream has seen nothing yet: its first frame is a full detection.
    assert!(
        !other
            .locate([&s.left, &s.right], ["l", "r"])
            .unwrap()
            .tracked
    );
}

/// An inlier count at the end of its type (as a Python caller may pass) makes a stream report
/// not found, not overflow: the sample's target cannot have usize::MAX inliers.
#[test]
fn an_inlier_count_at_the_end_of_its_type_gives_not_found_in_a_stream() {
    let (s, locator) = sample_locator();
    let mut params = locator.params().clone();
    params.detect.min_inliers = usize::MAX;
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let strict = Locator::new(model, s.rig.clone(), params).unwrap();
    let mut stream = surfgrasp::Stream::new(&strict);
    for _ in 0..2 {
        let frame = stream.locate([&s.left, &s.right], ["l", "r"]).unwrap();
        assert!(frame.found().is_none());
    }
    // The same pair with the default settings is found: the limits are what failed it.
    assert!(locator.locate(&s.left, &s.right).unwrap().found().is_some());
}

#[test]
fn a_stream_holds_a_rig_without_calibration_sizes_to_its_first_pair() {
    use surfgrasp::StereoPair;
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let mut rig = s.rig.clone();
    for cam in [&mut rig.left, &mut rig.right] {
        (cam.width, cam.height) = (0, 0);
    }
    let (wide_l, wide_r) = (s.left.upsampled_2x(), s.right.upsampled_2x());
    let pair = |wide: bool, n: usize| {
        let (l, r) = match wide {
            true => (wide_l.clone(), wide_r.clone()),
            false => (s.left.clone(), s.right.clone()),
        };
        Ok(StereoPair::new(l, r, [format!("l{n}"), format!("r{n}")]))
    };
    let locator = Locator::new(model, rig, LocateParams::default())
        .unwrap()
        .with_rig_name("rig.yaml");
    // Alone, the wide pair is located with the one camera matrix, which fits neither size
    // for both: the distance comes out wrong.
    let alone = locator.locate(&wide_l, &wide_r).unwrap();
    let wrong = alone.found().expect("the wide pair alone is located");
    assert!((wrong.camera_xyz - s.truth_camera_xyz).norm() > 0.01);
    // In a stream, the first pair fixes the sizes: the wide one is refused, naming both.
    let frames: Vec<_> = locator
        .stream([pair(false, 0), pair(true, 1), pair(false, 2)])
        .collect();
    let first = frames[0]
        .as_ref()
        .unwrap()
        .found()
        .expect("the sample is found");
    assert!((first.camera_xyz - s.truth_camera_xyz).norm() < 2e-3);
    let e = frames[1].as_ref().unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, surfgrasp::Error::StreamSizeChanged { .. }),
        "{text}"
    );
    let sizes = format!(
        "{}x{} px but the stream's first left image, l0, is {}x{}",
        wide_l.width(),
        wide_l.height(),
        s.left.width(),
        s.left.height()
    );
    assert!(text.starts_with("l1: ") && text.contains(&sizes) && text.contains("rig.yaml"));
    // The stream goes on with the first pair's size.
    let last = frames[2].as_ref().unwrap().found().expect("found again");
    assert!((last.camera_xyz - s.truth_camera_xyz).norm() < 2e-3);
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
/// locate four different pairs at once get what one thread gets for each, found or not.
#[test]
fn the_locator_is_shared_between_threads() {
    fn shareable<T: Send + Sync>() {}
    shareable::<Locator>();
    shareable::<surfgrasp::Frame>();
    shareable::<surfgrasp::Error>();
    let (s, locator) = sample_locator();
    let (w, h) = (s.left.width(), s.left.height());
    let dimmer = |g: &GrayImage| {
        let px = g
            .to_u8()
            .iter()
            .map(|&v| (v as u32 * 3 / 4) as u8)
            .collect();
        GrayImage::from_u8(w, h, px).unwrap()
    };
    let blank = GrayImage::from_u8(w, h, vec![128; w * h]).unwrap();
    let pairs = [
        (s.left.clone(), s.right.clone()),
        (dimmer(&s.left), dimmer(&s.right)),
        (s.right.clone(), s.left.clone()),
        (blank.clone(), blank),
    ];
    let answer = |f: surfgrasp::Frame| match f.outcome() {
        Outcome::Found(found) => format!("found at {:?}", found.camera_xyz),
        Outcome::NotFound(why) => format!("not found: {why}"),
    };
    let alone: Vec<String> = pairs
        .iter()
        .map(|(l, r)| answer(locator.locate(l, r).unwrap()))
        .collect();
    assert!(
        alone[0].starts_with("found") && alone[1].starts_with("found"),
        "{alone:?}"
    );
    assert!(alone[3].starts_with("not found"), "{alone:?}");
    std::thread::scope(|scope| {
        let runs: Vec<_> = pairs
            .iter()
            .map(|(l, r)| scope.spawn(|| answer(locator.locate(l, r).unwrap())))
            .collect();
        for (r, want) in runs.into_iter().zip(&alone) {
            assert_eq!(&r.join().unwrap(), want);
        }
    });
}

/// A list whose line never ends is refused after a bounded read: of a 100 MB stream with no
/// newline, the list reads little more than its 64 KiB line limit (and its buffer), then
/// reports the line as too long; the next call ends the list.
#[test]
fn a_pair_list_line_that_never_ends_is_refused_after_a_bounded_read() {
    use std::io::Read;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    struct Counting<R>(R, Arc<AtomicUsize>);
    impl<R: Read> Read for Counting<R> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.0.read(buf)?;
            self.1.fetch_add(n, Ordering::Relaxed);
            Ok(n)
        }
    }
    let consumed = Arc::new(AtomicUsize::new(0));
    let endless = Counting(std::io::repeat(b'a').take(100_000_000), consumed.clone());
    let reader = std::io::BufReader::new(endless);
    let mut list = surfgrasp::locator::PairList::new(reader, "".into(), "stream".into());
    let e = list.next().expect("an item").unwrap_err().to_string();
    assert!(
        e.contains("stream line 1") && e.contains("longer than"),
        "{e}"
    );
    let read = consumed.load(Ordering::Relaxed);
    let limit = surfgrasp::locator::MAX_PAIR_LINE_BYTES;
    assert!(
        read <= limit + 8192 + 1,
        "read {read} bytes for a {limit}-byte limit"
    );
    assert!(list.next().is_none());
    // Lines within the limit, CRLF endings included, are pairs as before.
    let ok = std::io::Cursor::new(b"a.png b.png\r\n\n# c\nc.png d.png".to_vec());
    let pairs: Vec<_> = surfgrasp::locator::PairList::new(ok, "base".into(), "l".into())
        .map(|p| p.unwrap())
        .collect();
    assert_eq!(pairs.len(), 2);
    assert_eq!(pairs[0].paths[1], std::path::Path::new("base/b.png"));
    assert_eq!(pairs[1].paths[0], std::path::Path::new("base/c.png"));
    assert!(pairs.iter().all(|p| p.stamp_s.is_none()));
    // A third field is the pair's stamp in seconds; one that is not a finite number ends the
    // list with an error naming the line.
    let stamped = std::io::Cursor::new(b"a.png b.png 12.5\nc.png d.png -0.25e1\n".to_vec());
    let stamps: Vec<_> = surfgrasp::locator::PairList::new(stamped, "".into(), "l".into())
        .map(|p| p.unwrap().stamp_s)
        .collect();
    assert_eq!(stamps, [Some(12.5), Some(-2.5)]);
    for bad in ["a b nan", "a b inf", "a b 1s", "a b 1 2"] {
        let list = std::io::Cursor::new(format!("x.png y.png 1\n{bad}\nz.png w.png\n"));
        let got: Vec<_> = surfgrasp::locator::PairList::new(list, "".into(), "l".into()).collect();
        assert_eq!(got.len(), 2, "{bad}");
        let e = got[1].as_ref().unwrap_err().to_string();
        assert!(e.contains("l line 2") && e.contains("STAMP"), "{bad}: {e}");
    }
}

/// In a stream, a frame without the target looks again at 2x only right after a frame that
/// found it, or once `stream_second_look_every` frames have gone by without a look; the
/// frames in between say so. The list reader (which decodes each pair while the one before is
/// located) gives the same frames as the in-memory stream.
#[test]
fn a_stream_looks_again_after_losing_the_target_and_then_every_n_frames() {
    use surfgrasp::locator::PairList;
    use surfgrasp::StereoPair;
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let params = LocateParams {
        stream_second_look_every: 4,
        ..LocateParams::default()
    };
    let locator = Locator::new(model, s.rig.clone(), params).unwrap();
    // The mirrored views hold no target (SURF's descriptors are not mirror-invariant).
    let (empty_l, empty_r) = (s.left.mirrored(), s.right.mirrored());
    let with_target: Vec<bool> = (0..14).map(|i| i == 0 || i == 11).collect();
    let pair = |found: bool| {
        let (l, r) = if found {
            (s.left.clone(), s.right.clone())
        } else {
            (empty_l.clone(), empty_r.clone())
        };
        Ok(StereoPair::new(l, r, ["l".into(), "r".into()]))
    };
    let frames: Vec<_> = locator
        .stream(with_target.iter().map(|&f| pair(f)))
        .map(|f| f.unwrap())
        .collect();
    let found: Vec<bool> = frames.iter().map(|f| f.found().is_some()).collect();
    assert_eq!(found, with_target);
    let tried: Vec<usize> = (0..14).filter(|&i| frames[i].upsampled_tried()).collect();
    assert_eq!(tried, [1, 5, 9, 12], "after a find, then every 4th frame");
    let why = frames[2].localisation.not_found().unwrap().to_string();
    assert!(
        why.contains("no second look at 2x on this frame of the stream (within 3 frames)"),
        "{why}"
    );

    let dir = crate::common::temp_dir();
    let mut list = String::new();
    for (i, &f) in with_target.iter().enumerate() {
        let p = pair(f).unwrap();
        for (side, img) in [("l", &p.left), ("r", &p.right)] {
            let name = format!("{i}{side}.png");
            let px = img.to_u8();
            surfgrasp::image_io::save_gray_png(
                &dir.path().join(&name),
                img.width(),
                img.height(),
                &px,
            )
            .unwrap();
            list.push_str(&name);
            list.push(if side == "l" { ' ' } else { '\n' });
        }
    }
    let listed: Vec<_> = locator
        .stream_list(PairList::new(
            std::io::Cursor::new(list),
            dir.path().into(),
            "list".into(),
        ))
        .map(|f| f.unwrap().frame.unwrap())
        .collect();
    assert_eq!(listed.len(), frames.len());
    for (a, b) in listed.iter().zip(&frames) {
        assert_eq!(a.upsampled_tried(), b.upsampled_tried());
        assert_eq!(
            a.found().map(|f| f.camera_xyz),
            b.found().map(|f| f.camera_xyz)
        );
    }
}

/// Tracking in a stream: once found, the target is searched for first in a window around
/// where it was, and found there (`tracked`) at the full detection's position; with tracking
/// off, or when it leaves the view, every frame is a full detection.
#[test]
fn a_stream_tracks_what_it_found_and_falls_back_when_it_is_gone() {
    use surfgrasp::StereoPair;
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let (empty_l, empty_r) = (s.left.mirrored(), s.right.mirrored());
    let with_target = [true, true, true, false, true, true];
    let pairs = || {
        with_target.iter().map(|&f| {
            let (l, r) = if f {
                (s.left.clone(), s.right.clone())
            } else {
                (empty_l.clone(), empty_r.clone())
            };
            Ok(StereoPair::new(l, r, ["l".into(), "r".into()]))
        })
    };
    let run = |tracking: bool| {
        let params = LocateParams {
            stream_tracking: tracking,
            ..LocateParams::default()
        };
        let locator = Locator::new(model.clone(), s.rig.clone(), params).unwrap();
        locator
            .stream(pairs())
            .map(|f| f.unwrap())
            .collect::<Vec<_>>()
    };
    let (tracked, full) = (run(true), run(false));
    let flags: Vec<bool> = tracked.iter().map(|f| f.tracked).collect();
    assert_eq!(flags, [false, true, true, false, false, true]);
    assert!(full.iter().all(|f| !f.tracked));
    for (i, (t, f)) in tracked.iter().zip(&full).enumerate() {
        assert_eq!(t.found().is_some(), with_target[i], "frame {i}");
        assert_eq!(f.found().is_some(), with_target[i], "frame {i}");
        if let (Some(a), Some(b)) = (t.found(), f.found()) {
            assert!(
                (a.camera_xyz - s.truth_camera_xyz).norm() < 2e-3,
                "frame {i}"
            );
            assert!(
                (a.camera_xyz - b.camera_xyz).norm() < 5e-4,
                "frame {i}: tracked and full differ"
            );
        }
    }
    // A tracked frame's features are those of its window only. From the second tracked frame
    // on (the first has no prediction's miss to size its radius by, and takes the window's
    // margin), only the keypoints within 12 px of where a model feature it matches appears
    // are described: here (the views do not move) where the frame before's homography puts a
    // model feature that was an inlier of the full detection in either view.
    assert!(tracked[1].features[0].len() < full[1].features[0].len());
    let ev = &tracked[0].localisation.evidence;
    let inlier_features: Vec<usize> = [&ev.left, &ev.right]
        .iter()
        .flat_map(|d| d.inliers.iter().map(|&i| d.matches[i].target))
        .collect();
    // Its keypoints are matched against those features and every one of the target image's
    // own: some of its inliers are image features the full detection did not count.
    let plain = model.plain_features.expect("a model with tilted views");
    let before = &tracked[1].localisation.evidence;
    let extra: Vec<usize> = [&before.left, &before.right]
        .iter()
        .flat_map(|d| d.inliers.iter().map(|&i| d.matches[i].target))
        .filter(|t| !inlier_features.contains(t))
        .collect();
    assert!(!extra.is_empty());
    assert!(extra.iter().all(|&t| t < plain), "{extra:?}");
    for (v, seen) in [&before.left, &before.right].into_iter().enumerate() {
        let h = seen.outline().expect("found").homography;
        let expected: Vec<[f64; 2]> = inlier_features
            .iter()
            .map(|&i| {
                let k = model.features.keypoints[i];
                h.apply([k.x as f64, k.y as f64]).unwrap()
            })
            .collect();
        let described = &tracked[2].features[v].keypoints;
        assert!(described.len() >= seen.inliers.len() / 2, "view {v}");
        assert!(described.len() < tracked[1].features[v].len(), "view {v}");
        for k in described {
            let nearest = expected
                .iter()
                .map(|p| (p[0] - k.x as f64).hypot(p[1] - k.y as f64))
                .fold(f64::INFINITY, f64::min);
            // The prediction moves by the difference of the two frames' outlines, which the
            // same images keep small.
            assert!(
                nearest <= 12.0 + 0.1,
                "view {v}: a keypoint {nearest} px from any"
            );
        }
    }
}

/// `img` moved `dx` pixels along x (negative: to the left), the uncovered columns black.
fn shifted(img: &GrayImage, dx: isize) -> GrayImage {
    let (w, h) = (img.width(), img.height());
    let src = img.to_u8();
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let from = x as isize - dx;
            if (0..w as isize).contains(&from) {
                out[y * w + x] = src[y * w + from as usize];
            }
        }
    }
    GrayImage::from_u8(w, h, out).unwrap()
}

/// A pair that could not be read in the middle of a stream is a frame that passed: the
/// target moving 20 px a frame is predicted 40 px on after it, and tracked there. (Predicted
/// one frame on, it would be looked for 20 px short, beyond the 12 px within which a tracked
/// frame describes keypoints, and the full detection would run.)
#[test]
fn a_stream_predicts_across_a_pair_it_could_not_read() {
    use surfgrasp::{Error, StereoPair};
    let (s, locator) = sample_locator();
    // Frames 0-5, the target 20 px further left each; frame 3 unreadable.
    let pair = |k: isize| {
        let (l, r) = (shifted(&s.left, -20 * k), shifted(&s.right, -20 * k));
        StereoPair::new(l, r, [format!("l{k}"), format!("r{k}")])
    };
    let pairs = (0..6).map(|k| match k {
        3 => Err(Error::file("l3.png", "could not be read")),
        k => Ok(pair(k)),
    });
    let frames: Vec<_> = locator.stream(pairs).collect();
    assert!(frames[3].is_err());
    let tracked: Vec<Option<bool>> = frames
        .iter()
        .map(|f| f.as_ref().ok().map(|f| f.tracked))
        .collect();
    assert_eq!(
        tracked,
        [
            Some(false),
            Some(true),
            Some(true),
            None,
            Some(true),
            Some(true)
        ]
    );
    // Each tracked position is the one the full detection gives on the same pair.
    for k in [1, 2, 4, 5] {
        let t = frames[k].as_ref().unwrap().found().expect("tracked");
        let p = pair(k as isize);
        let full = locator.locate(&p.left, &p.right).unwrap();
        let f = full.found().expect("found alone");
        assert!((t.camera_xyz - f.camera_xyz).norm() < 5e-4, "frame {k}");
    }
}

/// Stamped pairs: the track moves by the time that passed, so pairs that never arrive (a
/// locator slower than its camera) cost no tracking. The target moves 10 px every 0.1 s and
/// the pairs of 0.3 to 0.7 s are missing; counted in frames, the pair of 0.8 s would be
/// predicted 50 px short, outside the window a tracked frame searches. A stamp that is not
/// finite is an error, and one that goes back gets the full detection.
#[test]
fn a_stamped_stream_predicts_by_the_time_between_pairs() {
    use surfgrasp::{StereoPair, Stream};
    let (s, locator) = sample_locator();
    let at = |t: f64| {
        let dx = (-100.0 * t).round() as isize;
        (shifted(&s.left, dx), shifted(&s.right, dx))
    };
    let stamps = [0.0, 0.1, 0.2, 0.8, 0.9];
    let pairs = |stamped: bool| {
        stamps.map(|t| {
            let (l, r) = at(t);
            let pair = StereoPair::new(l, r, ["l".into(), "r".into()]);
            Ok(if stamped { pair.with_stamp(t) } else { pair })
        })
    };
    let tracked = |stamped: bool| -> Vec<bool> {
        let frames = locator.stream(pairs(stamped));
        frames.map(|f| f.unwrap().tracked).collect()
    };
    assert_eq!(tracked(true), [false, true, true, true, true]);
    assert_eq!(tracked(false), [false, true, true, false, true]);
    // Pair by pair: each tracked position is the full detection's on the same pair.
    let mut stream = Stream::new(&locator);
    for (t, want_tracked) in [(0.0, false), (0.1, true), (0.2, true), (0.8, true)] {
        let (l, r) = at(t);
        let frame = stream.locate_at([&l, &r], ["l", "r"], t).unwrap();
        assert_eq!(frame.tracked, want_tracked, "at {t} s");
        let alone = locator.locate(&l, &r).unwrap();
        let (a, b) = (frame.found().unwrap(), alone.found().unwrap());
        assert!((a.camera_xyz - b.camera_xyz).norm() < 5e-4, "at {t} s");
    }
    let (l, r) = at(0.9);
    let e = stream
        .locate_at([&l, &r], ["l", "r"], f64::NAN)
        .unwrap_err();
    assert!(e.to_string().contains("stamp"), "{e}");
    // The stream goes on, 0.2 s on from the last pair it located.
    let (l, r) = at(1.0);
    assert!(stream.locate_at([&l, &r], ["l", "r"], 1.0).unwrap().tracked);
    // Back in time: detected in full, and found.
    let (l, r) = at(0.95);
    let back = stream.locate_at([&l, &r], ["l", "r"], 0.95).unwrap();
    assert!(!back.tracked && back.found().is_some());
}

/// While one instance is tracked, the whole frame is still searched every
/// `stream_search_every` frames (another instance may have come into view); with one
/// instance wanted, never again while tracking holds.
#[test]
fn a_tracked_stream_searches_the_whole_frame_every_n_frames() {
    use surfgrasp::StereoPair;
    let s = paper_sample().unwrap();
    let model = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    let flags = |params: LocateParams| -> Vec<bool> {
        let pairs = (0..10).map(|_| {
            Ok(StereoPair::new(
                s.left.clone(),
                s.right.clone(),
                ["l".into(), "r".into()],
            ))
        });
        let locator = Locator::new(model.clone(), s.rig.clone(), params).unwrap();
        locator.stream(pairs).map(|f| f.unwrap().tracked).collect()
    };
    let every4 = LocateParams {
        stream_search_every: 4,
        ..LocateParams::default()
    };
    let t = [false, true, true, true];
    assert_eq!(flags(every4), [&t[..], &t[..], &t[..2]].concat());
    let one = LocateParams {
        stream_search_every: 4,
        max_instances: 1,
        ..LocateParams::default()
    };
    let mut all = vec![true; 10];
    all[0] = false;
    assert_eq!(flags(one), all);
}

/// A catalogue large enough for the descriptor index's tree (24 targets: over 4096 features
/// of each Laplacian sign), the sample's target last: the one instance in the scene is found
/// by the search of every target, within 2 mm of the truth, under its name; the decoys, which
/// the scene does not hold, are not reported; two catalogues of one name, or none, are refused.
#[test]
fn a_catalogue_of_targets_finds_the_one_in_the_scene() {
    let s = paper_sample().unwrap();
    let (w, h) = (s.target.width(), s.target.height());
    let mut models: Vec<TargetModel> = (1..24u64)
        .map(|k| {
            let px = surfgrasp_synth::texture::texture_u8(w, h, 500 + k);
            let img = GrayImage::from_u8(w, h, px).unwrap();
            let mut m = TargetModel::build(&img, &Default::default(), "decoy").unwrap();
            m.name = Some(format!("decoy {k}"));
            m
        })
        .collect();
    let mut target = TargetModel::build(&s.target, &Default::default(), "t").unwrap();
    target.name = Some("sample".into());
    target.target_size_m = Some(s.target_size_m);
    models.push(target);
    let features: usize = models.iter().map(|m| m.features.len()).sum();
    assert!(
        features > 2 * 4096,
        "{features} features: the tree must be in use"
    );
    let locator =
        Locator::with_targets(models.clone(), s.rig.clone(), LocateParams::default()).unwrap();
    let frame = locator.locate(&s.left, &s.right).unwrap();
    let objects = &frame.objects.objects;
    assert_eq!(
        objects.len(),
        1,
        "{:?}",
        objects.iter().map(|o| o.target).collect::<Vec<_>>()
    );
    assert_eq!(locator.target_names()[objects[0].target], "sample");
    let f = objects[0].localisation.found().unwrap();
    assert!((f.camera_xyz - s.truth_camera_xyz).norm() < 2e-3);
    // The first target (a decoy) is what the single-target fields report: not found.
    assert!(frame.found().is_none());
    models[3].name = Some("decoy 1".into());
    let twice = Locator::with_targets(models, s.rig.clone(), LocateParams::default());
    assert!(twice.unwrap_err().to_string().contains("\"decoy 1\""));
    assert!(Locator::with_targets(Vec::new(), s.rig.clone(), LocateParams::default()).is_err());
}
