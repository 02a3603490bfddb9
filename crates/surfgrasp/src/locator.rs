//! The entry point a robot application calls: a [`Locator`] holds the target model, the rig
//! (with its robot transform) and the settings, and locates the target in stereo pairs, one
//! at a time ([`Locator::locate`]) or as a stream ([`Locator::stream`], and
//! [`Locator::stream_list`] for a list of image files).
//!
//! Each pair runs stages 1-4: the features of both views (in parallel), then
//! [`localisation::localise`]; when the target is not found, a second look at twice the
//! resolution.
//!
//! Why the second look: a far target covers few pixels, and its texture's fine detail falls
//! below SURF's smallest filter (9 px, scale 1.2), so each view keeps only a handful of the
//! model's features (4-7 homography inliers on the synthetic set's misses beyond 0.7 m).
//! Doubling the scene images, as SIFT does for every image (Lowe 2004, section 3.3), brings
//! those features back. It costs about four times the features' time, so it is spent only on
//! frames where the native resolution found nothing: a frame where the target is found is
//! exactly what it was without the retry. A retry's result passes every check of
//! [`localisation::localise`] on its own, so "found" means the same in both passes.

use crate::util::elapsed_ms;
use std::borrow::Cow;
use std::fmt;
use std::io::BufRead;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use surfgrasp_surf::Features;

use crate::error::{Error, Result};
use crate::features;
use crate::geometry::{Point, View};
use crate::identities::Identities;
use crate::image_io::{load_gray, GrayImage};
use crate::localisation::{
    self, Found, Localisation, LocateParams, Method, NotFound, Outcome, MAX_INSTANCES_LIMIT,
};
use crate::matching::index::TargetIndex;
use crate::model::TargetModel;
use crate::moment::Moment;
use crate::objects::{locate_objects, Object, Objects, Search};
use crate::stereo::rig::StereoRig;

mod track;
use track::Track;

/// Wall-clock times of one pair, milliseconds, decoding excluded.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct PairTiming {
    /// Both views' features at the native resolution (computed in parallel).
    pub features: f64,
    /// Recognition, triangulation and pose on them.
    pub recognition_and_triangulation: f64,
    /// The second look at 2x, features and recognition together, when it ran.
    pub upsampled_retry: Option<f64>,
    /// In a stream, the search where the target was predicted, when it ran (found or not;
    /// when not, the full detection's times follow it).
    pub tracking: Option<f64>,
    /// Everything above.
    pub total: f64,
}

/// An image of a pair: where it came from and its size.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageInfo {
    pub name: String,
    pub width: usize,
    pub height: usize,
}

impl ImageInfo {
    /// The names and sizes of a pair's two images.
    fn of(images: [&GrayImage; 2], names: [&str; 2]) -> [ImageInfo; 2] {
        [0, 1].map(|i| ImageInfo {
            name: names[i].to_string(),
            width: images[i].width(),
            height: images[i].height(),
        })
    }
}

/// The result of one stereo pair.
#[derive(Clone, Debug)]
pub struct Frame {
    pub localisation: Localisation,
    /// The features the localisation's indices refer to: the native ones, or the upsampled
    /// pass's when that found the target.
    pub features: [Features; 2],
    /// The left and right images.
    pub images: [ImageInfo; 2],
    /// Whether the result was found on the images upsampled 2x: the second look's, or (with
    /// `tracked`) a stream's windows upsampled because the frame before was found so.
    pub upsampled: bool,
    /// Whether the target was found by tracking (in the region where the stream predicted
    /// it) rather than by the full detection.
    pub tracked: bool,
    pub timing: PairTiming,
    /// Every instance of every target located ([`crate::objects`]; a tracked frame holds
    /// only the tracked instance), and the sightings rejected.
    pub objects: Objects,
}

impl Frame {
    /// Found (where, and the pose) or not found (why).
    pub fn outcome(&self) -> &Outcome {
        &self.localisation.outcome
    }

    /// Where the target is, when found.
    pub fn found(&self) -> Option<&Found> {
        self.localisation.found()
    }

    /// Whether the second look at 2x ran (its time is then in the timing).
    pub fn upsampled_tried(&self) -> bool {
        self.timing.upsampled_retry.is_some()
    }
}

/// A decoded stereo pair, with the names its images are reported by.
#[derive(Clone, Debug)]
pub struct StereoPair {
    pub left: GrayImage,
    pub right: GrayImage,
    pub names: [String; 2],
    /// The time decoding took, milliseconds (0 for pairs made in memory).
    pub decode_ms: f64,
    /// When the pair was taken, seconds on any clock that does not go back ([`Stream::locate_at`]);
    /// `None`: one frame after the pair before.
    pub stamp_s: Option<f64>,
}

impl StereoPair {
    /// Two images already in memory.
    pub fn new(left: GrayImage, right: GrayImage, names: [String; 2]) -> Self {
        StereoPair {
            left,
            right,
            names,
            decode_ms: 0.0,
            stamp_s: None,
        }
    }

    /// The pair, taken at `stamp_s` seconds ([`StereoPair::stamp_s`]).
    pub fn with_stamp(mut self, stamp_s: f64) -> Self {
        self.stamp_s = Some(stamp_s);
        self
    }

    /// Reads and decodes the two image files.
    pub fn load(left: &Path, right: &Path) -> Result<Self> {
        let t = Instant::now();
        let (l, r) = (load_gray(left)?, load_gray(right)?);
        Ok(StereoPair {
            left: l,
            right: r,
            names: [left.display().to_string(), right.display().to_string()],
            decode_ms: elapsed_ms(t),
            stamp_s: None,
        })
    }
}

/// Longest line a list of pairs may have, in bytes (64 KiB: two paths of any file system fit
/// many times over). A longer line is refused once this much of it is read, so a stream that
/// never sends a newline cannot make the reader buffer without end.
pub const MAX_PAIR_LINE_BYTES: usize = 64 * 1024;

/// A list of stereo pairs, one `LEFT RIGHT [STAMP]` pair of image paths per line, optionally
/// with the time the pair was taken in seconds (blank lines and lines starting with `#` are
/// skipped; paths are relative to `base`), read as the lines arrive: each item is a
/// [`ListedPair`], or the error of a line that cannot be read, is longer than
/// [`MAX_PAIR_LINE_BYTES`], or is not two paths and a finite stamp (which ends the list).
pub struct PairList<R> {
    reader: R,
    base: PathBuf,
    name: String,
    line: usize,
    failed: bool,
}

impl PairList<Box<dyn BufRead>> {
    /// The list in a file, its paths relative to the file's folder; `-` is standard input,
    /// read as lines arrive, its paths relative to the working directory.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        if path.as_os_str() == "-" {
            let stdin: Box<dyn BufRead> = Box::new(std::io::stdin().lock());
            return Ok(PairList::new(stdin, PathBuf::new(), "<stdin>".into()));
        }
        let name = path.display().to_string();
        let f = std::fs::File::open(path)
            .map_err(|e| Error::file(&name, format!("cannot open the pair list: {e}")))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let reader: Box<dyn BufRead> = Box::new(std::io::BufReader::new(f));
        Ok(PairList::new(reader, base, name))
    }

    /// The name the list is reported by.
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl<R: BufRead> PairList<R> {
    /// The list read from `reader`, paths relative to `base`, `name` naming it in errors.
    pub fn new(reader: R, base: PathBuf, name: String) -> Self {
        PairList {
            reader,
            base,
            name,
            line: 0,
            failed: false,
        }
    }

    /// The next line, without its newline; `None` at the end. Reads at most
    /// [`MAX_PAIR_LINE_BYTES`] + 1 bytes of it.
    fn next_line(&mut self) -> Option<Result<String>> {
        use std::io::Read;
        let mut buf = Vec::new();
        let limit = MAX_PAIR_LINE_BYTES as u64 + 1;
        let read = (&mut self.reader).take(limit).read_until(b'\n', &mut buf);
        self.line += 1;
        let fail = |problem: String| Error::PairList {
            list: self.name.clone(),
            line: self.line,
            problem,
        };
        match read {
            Ok(0) => None,
            Err(err) => Some(Err(Error::PairListRead {
                list: self.name.clone(),
                line: self.line,
                err,
            })),
            Ok(_) if buf.last() != Some(&b'\n') && buf.len() > MAX_PAIR_LINE_BYTES => {
                Some(Err(fail(format!(
                    "the line is longer than {MAX_PAIR_LINE_BYTES} bytes: refused"
                ))))
            }
            Ok(_) => Some(
                String::from_utf8(buf)
                    .map(|l| l.trim_end_matches(['\n', '\r']).to_string())
                    .map_err(|_| fail("the line is not UTF-8 text".into())),
            ),
        }
    }
}

/// One line of a [`PairList`]: the pair's image files, and its stamp when the line gives one.
#[derive(Clone, Debug, PartialEq)]
pub struct ListedPair {
    pub paths: [PathBuf; 2],
    /// Seconds ([`StereoPair::stamp_s`]).
    pub stamp_s: Option<f64>,
}

impl<R: BufRead> Iterator for PairList<R> {
    type Item = Result<ListedPair>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            let line = match self.next_line()? {
                Ok(l) => l,
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            };
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split_whitespace().collect();
            let (l, r, stamp) = match fields[..] {
                [l, r] => (l, r, Ok(None)),
                [l, r, t] => (l, r, stamp_field(t).map(Some)),
                _ => ("", "", Err(format!("got {} field(s)", fields.len()))),
            };
            let stamp_s = match stamp {
                Ok(s) => s,
                Err(why) => {
                    self.failed = true;
                    return Some(Err(Error::PairList {
                        list: self.name.clone(),
                        line: self.line,
                        problem: format!(
                            "expected two image paths and an optional stamp in seconds, \
                             LEFT RIGHT [STAMP]: {why}: {line:?}"
                        ),
                    }));
                }
            };
            let paths = [self.base.join(l), self.base.join(r)];
            return Some(Ok(ListedPair { paths, stamp_s }));
        }
    }
}

/// A pair list's stamp field: a finite number of seconds.
fn stamp_field(t: &str) -> std::result::Result<f64, String> {
    match t.parse::<f64>() {
        Ok(s) if s.is_finite() => Ok(s),
        _ => Err(format!("the stamp {t:?} is not a finite number of seconds")),
    }
}

/// One pair of a [`PairList`], located or not.
#[derive(Debug)]
pub struct ListedFrame {
    /// The pair's image files.
    pub paths: [PathBuf; 2],
    /// Decoding time, milliseconds (0 when the files could not be read).
    pub decode_ms: f64,
    /// The line's stamp, seconds.
    pub stamp_s: Option<f64>,
    /// The frame, or why the pair could not be read or located.
    pub frame: Result<Frame>,
}

/// Locates one target in stereo pairs.
///
/// ```
/// # fn main() -> surfgrasp::Result<()> {
/// # let s = surfgrasp_synth::stereo_sample::paper_sample()?;
/// # let (target, rig, left, right) = (s.target, s.rig, s.left, s.right);
/// use surfgrasp::{LocateParams, Locator, Outcome, TargetModel};
/// let model = TargetModel::build(&target, &Default::default(), "target")?;
/// let locator = Locator::new(model, rig, LocateParams::default())?;
/// match locator.locate(&left, &right)?.outcome() {
///     Outcome::Found(f) => println!("robot frame: {:?}", f.robot_xyz),
///     Outcome::NotFound(why) => println!("not found: {why}"),
/// }
/// # Ok(())
/// # }
/// ```
#[derive(Clone)]
pub struct Locator {
    /// The targets; the first is the one the single-target fields report.
    targets: Vec<TargetModel>,
    names: Vec<String>,
    /// Every target's features, for the search of several instances.
    index: Arc<TargetIndex>,
    rig: StereoRig,
    params: LocateParams,
    rig_name: String,
}

impl fmt::Debug for Locator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Locator")
            .field("targets", &self.names)
            .field("rig", &self.rig)
            .field("params", &self.params)
            .field("rig_name", &self.rig_name)
            .finish_non_exhaustive()
    }
}

impl Locator {
    /// A locator for `model` seen by `rig` (whose robot section, when present, gives the
    /// robot frame), with `params`. Errors for settings no localisation can work with.
    pub fn new(model: TargetModel, rig: StereoRig, params: LocateParams) -> Result<Self> {
        Self::with_targets(vec![model], rig, params)
    }

    /// A locator for several targets ([`crate::objects`]): each frame's features are computed
    /// once and searched for every instance of each. The first target is the one the
    /// single-target results ([`Frame::localisation`]) report. Each target is named by its
    /// [`TargetModel::name`] (`target 1`, `target 2`, ... when it has none). Errors for no
    /// targets, two of one name, or targets whose SURF settings differ (one scene's features
    /// cannot serve them all).
    pub fn with_targets(
        targets: Vec<TargetModel>,
        rig: StereoRig,
        params: LocateParams,
    ) -> Result<Self> {
        check_params(&params)?;
        let names = target_names(&targets)?;
        let all: Vec<&Features> = targets.iter().map(|t| &t.features).collect();
        let gate = params.detect.matching.laplacian_gate;
        let index = Arc::new(TargetIndex::new(&all, gate));
        Ok(Locator {
            targets,
            names,
            index,
            rig,
            params,
            rig_name: "the rig".into(),
        })
    }

    /// The name the rig is reported by (its files) in errors.
    pub fn with_rig_name(mut self, name: impl Into<String>) -> Self {
        self.rig_name = name.into();
        self
    }

    /// The first target's model.
    pub fn model(&self) -> &TargetModel {
        &self.targets[0]
    }

    /// Every target's model, in order.
    pub fn targets(&self) -> &[TargetModel] {
        &self.targets
    }

    /// Every target's name, in order.
    pub fn target_names(&self) -> &[String] {
        &self.names
    }

    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    pub fn params(&self) -> &LocateParams {
        &self.params
    }

    /// The name the rig is reported by ([`Locator::with_rig_name`]).
    pub fn rig_name(&self) -> &str {
        &self.rig_name
    }

    /// Locates the target in one stereo pair.
    pub fn locate(&self, left: &GrayImage, right: &GrayImage) -> Result<Frame> {
        self.locate_named([left, right], ["left image", "right image"])
    }

    /// Locates the target in a decoded pair.
    pub fn locate_pair(&self, pair: &StereoPair) -> Result<Frame> {
        self.locate_named([&pair.left, &pair.right], [&pair.names[0], &pair.names[1]])
    }

    /// Locates the target in every pair, lazily, in order: a camera loop. A pair that is an
    /// error stays one; the others go on. The second look at 2x follows the stream's rule
    /// ([`LocateParams::stream_second_look_every`]).
    pub fn stream<'a, I>(&'a self, pairs: I) -> impl Iterator<Item = Result<Frame>> + 'a
    where
        I: IntoIterator<Item = Result<StereoPair>> + 'a,
    {
        let mut stream = Stream::new(self);
        pairs.into_iter().map(move |pair| stream.locate_pair(pair))
    }

    /// Locates the target in every pair of a list of image files, lazily, in order, as
    /// [`Locator::stream`] does, decoding each pair while the one before it is located (on a
    /// thread of its own; the list is read here, so it need not be `Send`). An
    /// item is an error when the list cannot be read or a line is not two paths (either ends
    /// the list); a pair whose files cannot be read or located is a [`ListedFrame`] whose
    /// `frame` is the error.
    pub fn stream_list<'a, R: BufRead + 'a>(
        &'a self,
        mut list: PairList<R>,
    ) -> impl Iterator<Item = Result<ListedFrame>> + 'a {
        let mut stream = Stream::new(self);
        let mut next = list.next().map(|paths| paths.map(Decoding::start));
        std::iter::from_fn(move || {
            let (listed, pair) = match next.take()? {
                Ok(decoding) => decoding.finish(),
                Err(e) => return Some(Err(e)),
            };
            next = list.next().map(|paths| paths.map(Decoding::start));
            let decode_ms = pair.as_ref().map_or(0.0, |p| p.decode_ms);
            let frame = stream.locate_pair(pair);
            Some(Ok(ListedFrame {
                paths: listed.paths,
                decode_ms,
                stamp_s: listed.stamp_s,
                frame,
            }))
        })
    }

    /// Locates the target in `images` (left, right; `names` label errors and the frame),
    /// with the second look at 2x when [`LocateParams::upsampled_retry`] is set, the method
    /// is [`Method::Default`], neither image is larger than
    /// [`LocateParams::upsampled_retry_max_pixels`] and the native pass did not find the
    /// target. When neither pass finds it, the native pass's reason is reported with the
    /// retry's.
    pub fn locate_named(&self, images: [&GrayImage; 2], names: [&str; 2]) -> Result<Frame> {
        self.locate_frame(images, names, SecondLook::Allowed, &self.params)
    }

    /// The rig for images of these sizes (an error naming the image that does not fit).
    fn rig_for(&self, images: [&GrayImage; 2], names: [&str; 2]) -> Result<Cow<'_, StereoRig>> {
        let size = |i: usize| (images[i].width(), images[i].height(), names[i]);
        self.rig.for_images(size(0), size(1), &self.rig_name)
    }

    /// [`Locator::locate_named`], with the second look allowed or deferred by a stream, and
    /// the settings `params` (the locator's, or a tracking stream's
    /// [`Locator::whole_model`]).
    fn locate_frame(
        &self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        second_look: SecondLook,
        params: &LocateParams,
    ) -> Result<Frame> {
        let rig = self.rig_for(images, names)?;
        let features_of = |i: usize, upsampled: bool| {
            let f = if upsampled {
                features::extract_upsampled(images[i], &self.targets[0].params)
            } else {
                features::extract(images[i], &self.targets[0].params, None)
            };
            f.map(|f| f.0).map_err(|e| Error::surf(names[i], e))
        };
        let t0 = Instant::now();
        let (l, r) = rayon::join(|| features_of(0, false), || features_of(1, false));
        let (lf, rf) = (l?, r?);
        let features_ms = elapsed_ms(t0);
        let t1 = Instant::now();
        let mut loc =
            localisation::localise_on_images(self.model(), (&lf, &rf), images, &rig, params);
        let mut timing = PairTiming {
            features: features_ms,
            recognition_and_triangulation: elapsed_ms(t1),
            upsampled_retry: None,
            tracking: None,
            total: 0.0,
        };
        let mut features = [lf, rf];
        let mut upsampled = false;
        let p = params;
        let small = images
            .iter()
            .all(|im| im.width() * im.height() <= p.upsampled_retry_max_pixels);
        // With several targets, the second look is not taken: it would serve the first
        // target alone at the cost of a frame's features four times over.
        let wanted = p.upsampled_retry && p.method == Method::Default && self.targets.len() == 1;
        if let (true, Outcome::NotFound(native)) = (wanted, &loc.outcome) {
            let native = Box::new(native.clone());
            match (small, second_look) {
                (false, _) => {
                    loc.outcome = Outcome::NotFound(NotFound::TooLargeForSecondLook {
                        native,
                        max_pixels: p.upsampled_retry_max_pixels,
                    });
                }
                (true, SecondLook::DeferredFor(next_in)) => {
                    loc.outcome =
                        Outcome::NotFound(NotFound::SecondLookDeferred { native, next_in });
                }
                (true, SecondLook::Allowed) => {
                    let t2 = Instant::now();
                    // One view after the other, each parallel inside: at 2x, a view's response
                    // layers take about 20 MB, and two at once would take `locate` over 50 MB
                    // resident.
                    let (ul, ur) = (features_of(0, true)?, features_of(1, true)?);
                    let retry =
                        localisation::localise_on_images(self.model(), (&ul, &ur), images, &rig, p);
                    timing.upsampled_retry = Some(elapsed_ms(t2));
                    match retry.outcome {
                        Outcome::Found(_) => {
                            loc = retry;
                            features = [ul, ur];
                            upsampled = true;
                        }
                        Outcome::NotFound(why) => {
                            loc.outcome = Outcome::NotFound(NotFound::NorUpsampled {
                                native,
                                upsampled: Box::new(why),
                            });
                        }
                    }
                }
            }
        }
        let t3 = Instant::now();
        let views = ([&features[0], &features[1]], images);
        let (loc, objects) = self.all_objects(loc, views, upsampled, &rig, p);
        timing.recognition_and_triangulation += elapsed_ms(t3);
        timing.total = elapsed_ms(t0);
        Ok(Frame {
            localisation: loc,
            features,
            images: ImageInfo::of(images, names),
            upsampled,
            tracked: false,
            timing,
            objects,
        })
    }

    /// Every instance of every target ([`crate::objects::locate_objects`]) besides `first`,
    /// the first target's single-target result, which stays the frame's result and is one of
    /// the instances when found; when it was not found and the search found an instance of
    /// the first target, that instance (the best supported) becomes the frame's result. A
    /// result of the second look at 2x stands alone: its features are not the native ones.
    fn all_objects(
        &self,
        first: Localisation,
        (features, images): ([&Features; 2], [&GrayImage; 2]),
        upsampled: bool,
        rig: &StereoRig,
        params: &LocateParams,
    ) -> (Localisation, Objects) {
        let primary = first.found().is_some().then(|| Object {
            target: 0,
            instance: 0,
            localisation: first.clone(),
            primary: true,
            track_id: None,
        });
        if upsampled {
            let objects = primary.into_iter().collect();
            return (
                first,
                Objects {
                    objects,
                    rejected: Vec::new(),
                },
            );
        }
        let search = Search {
            targets: &self.targets,
            index: &self.index,
            images,
            rig,
            params,
        };
        let had_first = primary.is_some();
        let mut objects = locate_objects(&search, features, primary);
        if had_first {
            return (first, objects);
        }
        let best = objects
            .objects
            .iter_mut()
            .filter(|o| o.target == 0)
            .max_by_key(|o| (o.support(), std::cmp::Reverse(o.instance)));
        match best {
            Some(o) => {
                o.primary = true;
                let loc = o.localisation.clone();
                (loc, objects)
            }
            None => (first, objects),
        }
    }

    /// The locator's settings with every model feature matched at once
    /// ([`crate::detection::DetectParams::plain_first`] off).
    fn whole_model(&self) -> LocateParams {
        let mut p = self.params.clone();
        p.detect.plain_first = None;
        p
    }

    /// One frame of a stream: tracked where the memory predicts the target, when it found it
    /// in the frame before and tracking is on; otherwise (or when tracking does not find it)
    /// the full detection, with the second look by the stream's rule.
    fn locate_in_stream(
        &self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        memory: &StreamMemory,
    ) -> Result<Frame> {
        self.check_stream_size(images, names, memory)?;
        let mut tried = None;
        let tracking = self.params.stream_tracking
            && self.targets.len() == 1
            && memory.may_track(&self.params);
        if let (true, Some(track)) = (tracking, &memory.track) {
            let t0 = Instant::now();
            if let Some(frame) = self.locate_tracked(images, names, track)? {
                return Ok(frame);
            }
            tried = Some(elapsed_ms(t0));
        }
        // A tracking stream's detection seeds the track with its inliers, of both kinds of
        // model feature: the first look on the image's own would leave out the tilted views'.
        let first = match self.params.stream_tracking && self.targets.len() == 1 {
            true => Cow::Owned(self.whole_model()),
            false => Cow::Borrowed(&self.params),
        };
        let mut frame = self.locate_frame(images, names, memory.second_look(), &first)?;
        if let Some(ms) = tried {
            frame.timing.tracking = Some(ms);
            frame.timing.total += ms;
        }
        Ok(frame)
    }

    /// An error when a view's camera has no calibration size (it takes each image's) and
    /// `images` differ in size from the stream's first pair: a stream's camera does not
    /// change its resolution under one camera matrix, and a position from the wrong one would
    /// be confidently wrong (half the size, twice the distance).
    fn check_stream_size(
        &self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        memory: &StreamMemory,
    ) -> Result<()> {
        let Some(first) = &memory.first_images else {
            return Ok(());
        };
        let cameras = [&self.rig.left, &self.rig.right];
        for (v, view) in [View::Left, View::Right].into_iter().enumerate() {
            let size = (images[v].width(), images[v].height());
            let first_size = (first[v].width, first[v].height);
            if (cameras[v].width, cameras[v].height) == (0, 0) && size != first_size {
                return Err(Error::StreamSizeChanged {
                    image: names[v].to_string(),
                    size,
                    first: first[v].name.clone(),
                    first_size,
                    rig: self.rig_name.clone(),
                    view,
                });
            }
        }
        Ok(())
    }

    /// The features of `image`'s window `(x0, y0, w, h)`, in the whole image's pixels,
    /// found on the window upsampled 2x when `upsampled` (as the second look finds them on
    /// the whole image). With `expected` features, only keypoints where one of them should
    /// be are searched for (in the box of those places) and described: about a third of the
    /// window's.
    fn window_features(
        &self,
        image: &GrayImage,
        name: &str,
        (x0, y0, w, h): (usize, usize, usize, usize),
        expected: Option<track::Expected>,
        upsampled: bool,
    ) -> Result<Features> {
        let crop = image.crop(x0, y0, w, h);
        let crop = if upsampled { crop.upsampled_2x() } else { crop };
        let to_image = |k: &mut surfgrasp_surf::Keypoint| {
            if upsampled {
                features::from_upsampled(k);
            }
            k.x += x0 as f32;
            k.y += y0 as f32;
        };
        let keep = |k: &surfgrasp_surf::Keypoint| {
            let Some(e) = &expected else {
                return features::Kept::Yes;
            };
            let mut k = *k;
            to_image(&mut k);
            e.kept(&k)
        };
        let region = expected.as_ref().and_then(|e| match upsampled {
            true => e.region_upsampled((x0, y0)),
            false => e.region((x0, y0)),
        });
        let (mut f, _) = features::extract_kept(&crop, &self.targets[0].params, None, region, keep)
            .map_err(|e| Error::surf(name, e))?;
        f.keypoints.iter_mut().for_each(to_image);
        Ok(f)
    }

    /// The target searched for only where `track` predicts it: the features of a window
    /// around each view's predicted outline (aligned to SURF's coarsest sampling step, so
    /// that every octave's samples fall where they fall in the whole image, and keypoints
    /// well inside the window are the whole image's), matched against the model and put
    /// through every check of [`localisation::localise`], with at least `detect.min_inliers`
    /// inliers in each view.
    /// `None` when it does not find the target so, the windows would not save work, or SURF
    /// cannot take one.
    fn locate_tracked(
        &self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        track: &Track,
    ) -> Result<Option<Frame>> {
        let rig = self.rig_for(images, names)?;
        let align = self.targets[0].params.coarsest_step();
        let windows = [0, 1].map(|v| {
            let size = (images[v].width(), images[v].height());
            track.window(v, size, align)
        });
        let [Some(wl), Some(wr)] = windows else {
            return Ok(None);
        };
        let t0 = Instant::now();
        let features_in = |v: usize, window| {
            let expected = track.expected(v, self.model());
            self.window_features(images[v], names[v], window, expected, track.upsampled)
        };
        let (l, r) = rayon::join(|| features_in(0, wl), || features_in(1, wr));
        // A window SURF cannot take (none should: windows are at least 48 px) leaves the
        // pair to the full detection, which reports the error if the whole image has it too.
        let (Ok(lf), Ok(rf)) = (l, r) else {
            return Ok(None);
        };
        let features_ms = elapsed_ms(t0);
        let t1 = Instant::now();
        // Matched only against the features it was found by and the image's own (when the
        // memory says so); the matches then name the whole model's features. Those are all
        // matched: a first look on the image's own features would drop the tilted views' the
        // track kept.
        let params = self.whole_model();
        let matched = track.matched(self.model());
        let mut loc = match &matched {
            None => {
                localisation::localise_on_images(self.model(), (&lf, &rf), images, &rig, &params)
            }
            Some(ids) => {
                let subset = self.model().subset(ids);
                localisation::localise_on_images(&subset, (&lf, &rf), images, &rig, &params)
            }
        };
        // A track stands on both views firmly: matched against a part of the model, a weak
        // view's few inliers are a larger share of its matches than in the full detection,
        // which is then the better judge (on unrelated scenes listed one after another, a
        // tracked view of 7 inliers placed a centre 3.6 mm off).
        let firm = [&loc.evidence.left, &loc.evidence.right]
            .iter()
            .all(|d| d.inliers.len() >= self.params.detect.min_inliers);
        if loc.found().is_none() || !firm {
            return Ok(None);
        }
        if let Some(ids) = &matched {
            for d in [&mut loc.evidence.left, &mut loc.evidence.right] {
                for m in &mut d.matches {
                    m.target = ids[m.target];
                }
            }
        }
        let recognition = elapsed_ms(t1);
        let total = elapsed_ms(t0);
        let tracked = Object {
            target: 0,
            instance: 0,
            localisation: loc.clone(),
            primary: true,
            track_id: None,
        };
        Ok(Some(Frame {
            objects: Objects {
                objects: vec![tracked],
                rejected: Vec::new(),
            },
            localisation: loc,
            features: [lf, rf],
            images: ImageInfo::of(images, names),
            upsampled: track.upsampled,
            tracked: true,
            timing: PairTiming {
                features: features_ms,
                recognition_and_triangulation: recognition,
                upsampled_retry: None,
                tracking: Some(total),
                total,
            },
        }))
    }
}

/// A stream whose pairs are handed over one at a time (a camera's callback, a Python loop):
/// what [`Locator::stream`] carries from frame to frame (the track, the second look's rule,
/// the instances' identities, the first pair's sizes) beside the locator it belongs to, borrowed
/// (`Stream<&Locator>`) or shared (`Stream<Arc<Locator>>`).
pub struct Stream<L: Deref<Target = Locator>> {
    locator: L,
    memory: StreamMemory,
}

impl<L: Deref<Target = Locator>> Stream<L> {
    /// A stream of `locator`'s pairs, before the first.
    pub fn new(locator: L) -> Self {
        let memory = StreamMemory::new(&locator.params);
        Stream { locator, memory }
    }

    /// The locator.
    pub fn locator(&self) -> &Locator {
        &self.locator
    }

    /// Locates the target in the stream's next pair (`names` label errors and the frame), as
    /// [`Locator::stream`] does: tracked from the pair before where it can be, one frame on
    /// from it. An error leaves the stream as it was but for the frame that passed.
    pub fn locate(&mut self, images: [&GrayImage; 2], names: [&str; 2]) -> Result<Frame> {
        self.memory.advance(None);
        self.locate_next(images, names)
    }

    /// [`Stream::locate`] for a pair taken at `stamp_s` seconds (a camera's time stamp, on
    /// any clock that does not go back). Between stamped pairs the track moves by the time
    /// that passed, so pairs dropped on the way (a locator slower than the camera) cost no
    /// tracking. Where the track's velocity is per second (measured between stamped pairs)
    /// and this stamp is not after its pair's, the frame is detected in full. An error for a
    /// stamp that is not finite, which counts as a frame that passed.
    pub fn locate_at(
        &mut self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        stamp_s: f64,
    ) -> Result<Frame> {
        if !stamp_s.is_finite() {
            self.skip();
            return Err(Error::Parameter {
                name: "stamp",
                expected: "a finite number of seconds",
                value: stamp_s.to_string(),
            });
        }
        self.memory.advance(Some(stamp_s));
        self.locate_next(images, names)
    }

    /// Locates the pair the memory has advanced to, and takes note of the result.
    fn locate_next(&mut self, images: [&GrayImage; 2], names: [&str; 2]) -> Result<Frame> {
        let mut frame = self.locator.locate_in_stream(images, names, &self.memory);
        self.memory.record(frame.as_mut().ok());
        frame
    }

    /// The pair located ([`Stream::locate_at`] when it has a stamp, else [`Stream::locate`]),
    /// or, when it is an error (its files could not be read, say), the error, the stream
    /// taking note of it as [`Stream::skip`] does.
    pub fn locate_pair(&mut self, pair: Result<StereoPair>) -> Result<Frame> {
        let p = match pair {
            Ok(p) => p,
            Err(e) => {
                self.skip();
                return Err(e);
            }
        };
        let (images, names) = ([&p.left, &p.right], [&*p.names[0], &*p.names[1]]);
        self.locate_stamped(images, names, p.stamp_s)
    }

    /// [`Stream::locate_at`] when `stamp_s` is given, else [`Stream::locate`].
    pub fn locate_stamped(
        &mut self,
        images: [&GrayImage; 2],
        names: [&str; 2],
        stamp_s: Option<f64>,
    ) -> Result<Frame> {
        match stamp_s {
            Some(t) => self.locate_at(images, names, t),
            None => self.locate(images, names),
        }
    }

    /// Takes note of a pair that could not be handed over (a file that could not be read, an
    /// image that could not be decoded): the stream is left as an error pair leaves it, and
    /// the track's prediction covers the frame that passed.
    pub fn skip(&mut self) {
        self.memory.advance(None);
        self.memory.record(None);
    }
}

/// Whether a frame may take the second look at 2x.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SecondLook {
    Allowed,
    /// Not on this frame; the stream's next one within this many frames.
    DeferredFor(usize),
}

/// What a stream carries from one frame to the next: whether the last frame found the
/// target, and the frames since its last second look (or since it last found the target).
#[derive(Clone, Debug)]
struct StreamMemory {
    every: usize,
    /// Fewest model features worth matching alone: three times the fewest inliers.
    min_subset: usize,
    found_last: bool,
    since_second_look: usize,
    track: Option<Track>,
    /// Which instance is which across the frames.
    identities: Identities,
    /// Frames tracked since the last full detection, and the instances that one found.
    since_full: usize,
    full_instances: usize,
    /// The first pair located, whose sizes a rig without calibration sizes then holds to.
    first_images: Option<[ImageInfo; 2]>,
    /// The pair being located.
    now: Moment,
}

impl StreamMemory {
    fn new(params: &LocateParams) -> Self {
        StreamMemory {
            every: params.stream_second_look_every.max(1),
            min_subset: params.detect.min_inliers.saturating_mul(3),
            found_last: false,
            // The stream's first frame may look again.
            since_second_look: usize::MAX / 2,
            track: None,
            identities: Identities::default(),
            since_full: 0,
            full_instances: 0,
            first_images: None,
            now: Moment::default(),
        }
    }

    /// Moves on to the stream's next pair, taken at `stamp` seconds when known: the track's
    /// prediction then covers the time since the pair that made it ([`Track::elapsed`]).
    fn advance(&mut self, stamp: Option<f64>) {
        self.now = Moment {
            frame: self.now.frame + 1,
            stamp,
        };
        if let Some(t) = &mut self.track {
            t.elapsed = self.now.elapsed_since(&t.made, t.per_second);
        }
    }

    /// Whether the next frame may be tracked: a tracked frame follows one instance only, so
    /// the full detection runs while the last one found several, and, when more than one
    /// instance is wanted, at least every [`LocateParams::stream_search_every`] frames, so
    /// that an instance entering the view is found.
    fn may_track(&self, params: &LocateParams) -> bool {
        let every = params.stream_search_every.max(1);
        params.max_instances == 1 || (self.full_instances <= 1 && self.since_full + 1 < every)
    }

    /// The rule of [`LocateParams::stream_second_look_every`].
    fn second_look(&self) -> SecondLook {
        if self.found_last || self.since_second_look + 1 >= self.every {
            SecondLook::Allowed
        } else {
            SecondLook::DeferredFor(self.every - 1 - self.since_second_look)
        }
    }

    /// The model features the next frame's tracking expects (and matches, with the target
    /// image's own: [`Track::matched`]), after `frame` found the target, and the reference
    /// inlier count. After a full detection: its inliers' features, and its inlier count.
    /// After a tracked frame: the same features again, while tracking keeps at least two
    /// thirds of that support (a turning face shows features the set lacks); otherwise the
    /// whole model, once, to renew them. (At half the support, with only the keypoints near
    /// the set's expected features described, the rendered video kept
    /// a set of 84 features for seven frames, on about 36 inliers where the whole model gave
    /// 65, and the median error grew by a tenth.) The set is not narrowed to a tracked
    /// frame's own inliers: they are a part of it, and dropping the rest would lose the
    /// features that agree again a frame later (the homography, on fewer inliers, then places
    /// the centre less well across the viewing ray).
    fn next_model_features(&self, frame: &Frame) -> (Option<Vec<usize>>, usize) {
        let ev = &frame.localisation.evidence;
        let inliers = ev.left.inliers.len().min(ev.right.inliers.len());
        if let Some(t) = self
            .track
            .as_ref()
            .filter(|t| frame.tracked && t.model_features.is_some())
        {
            let keep = 3 * inliers >= 2 * t.reference_inliers;
            return (
                t.model_features.clone().filter(|_| keep),
                t.reference_inliers,
            );
        }
        let mut ids: Vec<usize> = [&ev.left, &ev.right]
            .iter()
            .flat_map(|d| d.inliers.iter().map(|&i| d.matches[i].target))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ((ids.len() >= self.min_subset).then_some(ids), inliers)
    }

    /// How fast the outline `corners` of the pair being located moved since the track's,
    /// and whether per second (both pairs stamped, this one later) or per frame; zero without
    /// a track.
    fn velocity(&self, corners: &[[Point; 4]; 2]) -> ([[Point; 4]; 2], bool) {
        let Some(t) = &self.track else {
            return ([[[0.0; 2]; 4]; 2], false);
        };
        // At least a frame: the memory counts every pair before it makes a track of it.
        let (dt, per_second) = self.now.interval_since(&t.made);
        let v = [0, 1].map(|v| {
            [0, 1, 2, 3].map(|i| {
                let (a, b) = (corners[v][i], t.corners[v][i]);
                [(a[0] - b[0]) / dt, (a[1] - b[1]) / dt]
            })
        });
        (v, per_second)
    }

    /// Takes note of a frame's result, giving its instances their track ids (`None`: the
    /// pair was an error, which changes nothing; [`StreamMemory::advance`] has counted it).
    fn record(&mut self, frame: Option<&mut Frame>) {
        let Some(frame) = frame else { return };
        if self.first_images.is_none() {
            self.first_images = Some(frame.images.clone());
        }
        self.identities
            .assign_at(&mut frame.objects.objects, self.now);
        if frame.tracked {
            self.since_full += 1;
        } else {
            self.since_full = 0;
            self.full_instances = frame.objects.objects.len();
        }
        self.found_last = frame.found().is_some();
        let ev = &frame.localisation.evidence;
        let outlines = (ev.left.outline(), ev.right.outline());
        self.track = match (self.found_last, outlines) {
            (true, (Some(l), Some(r))) => {
                let corners = [l.corners, r.corners];
                let (velocity, per_second) = self.velocity(&corners);
                let (model_features, reference_inliers) = self.next_model_features(frame);
                let miss_px = self.track.as_ref().and_then(|t| t.miss(&corners));
                Some(Track {
                    corners,
                    velocity,
                    elapsed: 1.0,
                    per_second,
                    made: self.now,
                    model_features,
                    reference_inliers,
                    miss_px,
                    upsampled: frame.upsampled,
                })
            }
            _ => None,
        };
        if self.found_last || frame.upsampled_tried() {
            self.since_second_look = 0;
        } else {
            self.since_second_look += 1;
        }
    }
}

/// A pair being decoded on a thread of its own while the caller works on the one before it.
struct Decoding {
    listed: ListedPair,
    result: std::sync::mpsc::Receiver<Result<StereoPair>>,
}

impl Decoding {
    fn start(listed: ListedPair) -> Self {
        let (send, result) = std::sync::mpsc::sync_channel(1);
        let [l, r] = listed.paths.clone();
        let stamp = listed.stamp_s;
        // A thread of its own, not the pool's: the caller waits for it, and a pool task
        // waited for from inside the pool could wait behind the waiting thread itself.
        std::thread::spawn(move || {
            // The receiver may be gone (the caller stopped reading): nothing to do then.
            let pair = StereoPair::load(&l, &r).map(|p| StereoPair {
                stamp_s: stamp,
                ..p
            });
            let _ = send.send(pair);
        });
        Decoding { listed, result }
    }

    fn finish(self) -> (ListedPair, Result<StereoPair>) {
        let pair = self.result.recv().unwrap_or_else(|_| {
            Err(Error::inconsistent(format!(
                "decoding {} and {} stopped without a result",
                self.listed.paths[0].display(),
                self.listed.paths[1].display()
            )))
        });
        (self.listed, pair)
    }
}

/// Settings no localisation can work with: a non-positive or non-finite threshold.
/// The targets' names ([`Locator::with_targets`]), or the error that forbids the set.
fn target_names(targets: &[TargetModel]) -> Result<Vec<String>> {
    let Some(first) = targets.first() else {
        return Err(Error::Inconsistent {
            problem: "no target to locate".into(),
        });
    };
    let mut names: Vec<String> = Vec::with_capacity(targets.len());
    for (i, t) in targets.iter().enumerate() {
        let name = t
            .name
            .clone()
            .unwrap_or_else(|| format!("target {}", i + 1));
        if names.contains(&name) {
            return Err(Error::Inconsistent {
                problem: format!("two targets are named {name:?}: each target needs its own name"),
            });
        }
        if t.params != first.params {
            return Err(Error::Inconsistent {
                problem: format!(
                    "target {name:?} was built with other SURF settings than target {:?}: one scene's features cannot serve both (build both models with the same settings)",
                    names.first().map_or(name.as_str(), String::as_str)
                ),
            });
        }
        names.push(name);
    }
    Ok(names)
}

fn check_params(p: &LocateParams) -> Result<()> {
    let positive = |name: &'static str, v: f64, unit: &'static str| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::Parameter {
                name,
                expected: unit,
                value: v.to_string(),
            })
        }
    };
    positive(
        "max_epipolar_px",
        p.max_epipolar_px,
        "a positive number of pixels",
    )?;
    positive(
        "detect.ransac.threshold_px",
        p.detect.ransac.threshold_px,
        "a positive number of pixels",
    )?;
    positive(
        "detect.matching.ratio",
        p.detect.matching.ratio as f64,
        "a positive number",
    )?;
    if !(1..=MAX_INSTANCES_LIMIT).contains(&p.max_instances) {
        return Err(Error::Parameter {
            name: "max_instances",
            expected: "a count from 1 to 256",
            value: p.max_instances.to_string(),
        });
    }
    Ok(())
}
