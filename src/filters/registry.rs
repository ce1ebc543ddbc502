//! The filters, declared. Adding one = a GLSL body in `glsl/filters/` plus an
//! entry here naming its parameters (in the order the body reads them as
//! `P(0)`, `P(1)`, ...; a colour takes three slots). A 3x3 body needs
//! nothing more; a sampling filter (`#define NPR_SAMPLE`, any footprint)
//! also says how many passes one iteration takes and whether it reads the
//! step's input beside its own (see `glsl/include/filter_api.glsl`).
#![forbid(unsafe_code)]

/// Where a colour parameter's default comes from.
#[derive(Clone, Copy, Debug)]
pub enum ColorDefault {
    Fixed([f32; 3]),
    /// The style's `[palette]` entry of this name.
    Palette(&'static str),
}

#[derive(Clone, Copy, Debug)]
pub enum ParamKind {
    Float {
        default: f32,
        min: f32,
        max: f32,
    },
    Color(ColorDefault),
    /// One of the named options; the shader sees its index.
    Choice {
        options: &'static [&'static str],
        default: usize,
    },
}

#[derive(Clone, Copy, Debug)]
pub struct ParamSpec {
    pub key: &'static str,
    pub kind: ParamKind,
    pub doc: &'static str,
}

#[derive(Debug)]
pub struct FilterSpec {
    /// Style-file name and GLSL file stem.
    pub name: &'static str,
    pub summary: &'static str,
    pub params: &'static [ParamSpec],
    /// Passes per iteration (a separable filter: 2, x then y); each sees
    /// its index as `pc.subpass`.
    pub subpasses: u32,
    /// Passes per iteration set by a choice parameter instead: its key and
    /// the count for each of its options.
    pub subpasses_by: Option<(&'static str, &'static [u32])>,
    /// Choice parameters whose option indices make the shaders'
    /// NPR_VARIANT (specialization constant 1), the first key fastest:
    /// with keys a (n options) and b, NPR_VARIANT = a + n * b. Each
    /// combination in use gets its own pipeline, the other options' code
    /// folded away.
    pub variant_by: &'static [&'static str],
    /// A separable filter's taps on each side, from its parameters: the
    /// shaders' NPR_RADIUS (specialization constant 2), so the tap loops
    /// are unrolled, one pipeline per radius in use.
    pub radius: Option<Radius>,
    /// Pass 0 only encodes the step's input (bilateral: into Lab) and runs
    /// in the first iteration alone: the last pass of every iteration but
    /// the last hands the encoding on (NPR_HANDS_ON, specialization
    /// constant 3), so the iterations between decode and encode nothing.
    pub encodes_once: bool,
    /// Reads the iteration's input (`orig_at`) beside the previous pass
    /// (copied at the start of iterations of more than one pass).
    pub original: bool,
    /// A sampling filter (`filter_sample`): never fused in registers.
    pub sampling: bool,
    /// A 3x3 body that reads only its own pixel (`#define NPR_POINTWISE`):
    /// never fused either, as a fused pair would recompute a halo it does
    /// not read (and its fused module, a minute of spirv-opt for quantize,
    /// is not built).
    pub pointwise: bool,
    /// A history step (`glsl/history/NAME.comp`): runs once per frame over
    /// the chain's picture with images kept from the previous frame, not as
    /// a filter body (see `src/filters/temporal.rs`).
    pub history: bool,
    /// A user GLSL filter named by a style (see `src/filters/user.rs`).
    pub user: Option<&'static super::user::UserFilter>,
}

/// Taps on each side: `min(ceil(factor * of[0] * of[1] ...), max)`, in f32
/// and in that order (the filter's sep_radius returns it as NPR_RADIUS).
#[derive(Clone, Copy, Debug)]
pub struct Radius {
    pub factor: f32,
    pub of: &'static [&'static str],
    pub max: u32,
}

/// A 3x3 body filter: one pass per iteration.
/// A 3x3 body filter's defaults (user filters start from it too).
pub const BODY_SPEC: FilterSpec = BODY;

const BODY: FilterSpec = FilterSpec {
    name: "",
    summary: "",
    params: &[],
    subpasses: 1,
    subpasses_by: None,
    variant_by: &[],
    radius: None,
    encodes_once: false,
    original: false,
    sampling: false,
    pointwise: false,
    history: false,
    user: None,
};

const fn choice(
    key: &'static str,
    options: &'static [&'static str],
    default: usize,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        kind: ParamKind::Choice { options, default },
        doc,
    }
}

/// The Sobel filter's choice of what non-ink pixels show (also the DoGs').
const BACKGROUND: ParamSpec = choice(
    "background",
    &["image", "white", "paper"],
    0,
    "what non-edge pixels show",
);

/// The DoG parameters; only the defaults of tau, epsilon and phi differ.
const fn dog_params(tau: f32, tau_max: f32, eps: f32, phi: f32) -> [ParamSpec; 9] {
    [
        float(
            "sigma",
            1.0,
            0.3,
            5.0,
            "the smaller Gaussian's sigma, pixels",
        ),
        float("k", 1.6, 1.05, 3.0, "ratio of the larger Gaussian's sigma"),
        float("tau", tau, 0.0, tau_max, "weight of the larger Gaussian"),
        float(
            "epsilon",
            eps,
            -1.0,
            1.0,
            "response at or above which a pixel is paper",
        ),
        float("phi", phi, 0.0, 1000.0, "sharpness of the ink falloff"),
        BACKGROUND,
        FLOW,
        SIGMA_T,
        float(
            "sigma_m",
            3.0,
            0.5,
            6.0,
            "with flow: smoothing along the edges, pixels",
        ),
    ]
}

/// Lines or strokes along a fixed frame, or along the image's structure
/// (the smoothed structure tensor: three more passes).
const FLOW: ParamSpec = choice(
    "flow",
    &["off", "tensor"],
    0,
    "follow the edges (the smoothed structure tensor): connected lines, curved strokes",
);

const SIGMA_T: ParamSpec = float(
    "sigma_t",
    2.0,
    0.5,
    5.0,
    "smoothing of the structure tensor, pixels",
);

const fn float(
    key: &'static str,
    default: f32,
    min: f32,
    max: f32,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        kind: ParamKind::Float { default, min, max },
        doc,
    }
}
const fn color(key: &'static str, default: ColorDefault, doc: &'static str) -> ParamSpec {
    ParamSpec {
        key,
        kind: ParamKind::Color(default),
        doc,
    }
}

/// Gooch constants of the thesis' video variant.
const SURFACE: [f32; 3] = [0.75, 0.75, 0.75];
const WARM: [f32; 3] = [0.6, 0.6, 0.0];
const COOL: [f32; 3] = [0.0, 0.0, 0.6];

pub const FILTERS: &[FilterSpec] = &[
    FilterSpec {
        name: "mean",
        summary: "3x3 mean: removes noise, simplifies edges",
        params: &[],
        ..BODY
    },
    FilterSpec {
        name: "snn",
        summary: "symmetric nearest neighbour: flat, edge-keeping 'oil paint' regions",
        params: &[],
        ..BODY
    },
    FilterSpec {
        name: "sobel",
        summary: "Sobel edges in black over the image, white or paper",
        params: &[
            float(
                "threshold",
                0.3,
                0.0,
                16.0,
                "grey gradient at or above which a pixel is ink",
            ),
            BACKGROUND,
        ],
        variant_by: &["background"],
        ..BODY
    },
    FilterSpec {
        name: "thicken",
        summary: "a pixel with more than one black neighbour turns black",
        params: &[],
        ..BODY
    },
    FilterSpec {
        name: "toon",
        summary: "toon colour bands by grey intensity (0.8 grey, color1, color2, black)",
        params: &[
            color(
                "color1",
                ColorDefault::Palette("color1"),
                "band for intensity in (0.5, 0.98]",
            ),
            color(
                "color2",
                ColorDefault::Palette("color2"),
                "band for intensity in (0.25, 0.5]",
            ),
        ],
        pointwise: true,
        ..BODY
    },
    FilterSpec {
        name: "gooch",
        summary: "Gooch cool-to-warm colouring by grey intensity",
        params: &[
            color("surface", ColorDefault::Fixed(SURFACE), "surface colour"),
            color(
                "warm",
                ColorDefault::Fixed(WARM),
                "warm colour (bright pixels)",
            ),
            color(
                "cool",
                ColorDefault::Fixed(COOL),
                "cool colour (dark pixels)",
            ),
            float(
                "diffuse_warm",
                0.45,
                0.0,
                1.0,
                "weight of the surface in the warm colour",
            ),
            float(
                "diffuse_cool",
                0.45,
                0.0,
                1.0,
                "weight of the surface in the cool colour",
            ),
        ],
        pointwise: true,
        ..BODY
    },
    FilterSpec {
        name: "bilateral",
        summary: "separable bilateral smoothing in CIELab: flattens regions, keeps edges",
        params: &[
            float(
                "sigma_d",
                3.0,
                0.5,
                6.0,
                "spatial sigma, pixels (radius 2 sigma)",
            ),
            float(
                "sigma_r",
                4.25,
                0.1,
                100.0,
                "range sigma, Lab units: colour differences that still blend",
            ),
        ],
        subpasses: 3,
        subpasses_by: None,
        variant_by: &[],
        radius: Some(Radius {
            factor: 2.0,
            of: &["sigma_d"],
            max: 12,
        }),
        encodes_once: true,
        original: true,
        sampling: true,
        pointwise: false,
        history: false,
        user: None,
    },
    FilterSpec {
        name: "dog",
        summary: "difference-of-Gaussians lines (2006): soft ink along edges",
        params: &dog_params(0.98, 1.0, 0.0, 100.0),
        subpasses: 3,
        subpasses_by: Some(("flow", &[3, 5])),
        variant_by: &["flow", "background"],
        radius: None,
        encodes_once: false,
        original: true,
        sampling: true,
        pointwise: false,
        history: false,
        user: None,
    },
    FilterSpec {
        name: "xdog",
        summary: "extended difference of Gaussians (2012): pencil and ink looks",
        params: &dog_params(20.0, 100.0, 0.4, 6.0),
        subpasses: 3,
        subpasses_by: Some(("flow", &[3, 5])),
        variant_by: &["flow", "background"],
        radius: None,
        encodes_once: false,
        original: true,
        sampling: true,
        pointwise: false,
        history: false,
        user: None,
    },
    FilterSpec {
        name: "quantize",
        summary: "soft luminance quantization: flat bands of Lab lightness",
        params: &[
            float("bins", 8.0, 2.0, 32.0, "number of lightness levels"),
            float(
                "phi_q",
                3.0,
                0.0,
                100.0,
                "sharpness of the step between levels (per Lab unit)",
            ),
        ],
        pointwise: true,
        ..BODY
    },
    FilterSpec {
        name: "kuwahara",
        summary: "anisotropic Kuwahara (2009): painterly strokes along the image's structure",
        params: &[
            float("radius", 6.0, 2.0, 12.0, "filter radius, pixels"),
            float(
                "q",
                8.0,
                1.0,
                16.0,
                "sharpness of the choice of the flattest sector",
            ),
            float(
                "alpha",
                1.0,
                0.1,
                10.0,
                "how far the ellipse stretches along edges (small: more)",
            ),
            SIGMA_T,
        ],
        subpasses: 4,
        subpasses_by: None,
        variant_by: &[],
        radius: None,
        encodes_once: false,
        original: true,
        sampling: true,
        pointwise: false,
        history: false,
        user: None,
    },
    FilterSpec {
        name: "halftone",
        summary: "print screens: CMYK or black AM dots, comic shading, ordered dither",
        params: &[
            float("cell", 6.0, 2.0, 32.0, "screen cell (dot pitch), pixels"),
            choice(
                "mode",
                &["cmyk", "mono", "shade", "dither"],
                0,
                "four CMYK screens, black dots, black dots over the colours, 8x8 Bayer",
            ),
            float(
                "angle",
                45.0,
                -90.0,
                90.0,
                "screen angle of mono and shade, degrees",
            ),
        ],
        sampling: true,
        variant_by: &["mode"],
        ..BODY
    },
    FilterSpec {
        name: "hatching",
        summary: "pencil hatching: nested stroke layers by darkness (a tonal art map)",
        params: &[
            float(
                "angle",
                45.0,
                -180.0,
                180.0,
                "direction of the first strokes, degrees",
            ),
            float(
                "spacing",
                6.0,
                2.0,
                24.0,
                "distance of the first strokes, pixels",
            ),
            float("tones", 6.0, 4.0, 8.0, "stroke layers from white to black"),
            choice(
                "background",
                &["image", "white", "paper"],
                2,
                "what the strokes are drawn on",
            ),
            FLOW,
            float(
                "sigma_t",
                4.0,
                0.5,
                5.0,
                "with flow: smoothing of the structure tensor, pixels",
            ),
        ],
        subpasses: 1,
        subpasses_by: Some(("flow", &[1, 4])),
        variant_by: &["flow", "background"],
        original: true,
        sampling: true,
        ..BODY
    },
    FilterSpec {
        name: "temporal",
        summary: "temporal coherence: keeps the last output where the input is still",
        params: &[
            float(
                "strength",
                0.8,
                0.0,
                1.0,
                "weight of the previous output where the input has not changed",
            ),
            float(
                "threshold",
                0.06,
                0.005,
                1.0,
                "3x3 mean colour change (0-1) at which a pixel follows the new frame",
            ),
        ],
        history: true,
        ..BODY
    },
];

pub fn find(name: &str) -> Option<&'static FilterSpec> {
    FILTERS.iter().find(|f| f.name == name)
}

pub fn names() -> Vec<&'static str> {
    FILTERS.iter().map(|f| f.name).collect()
}

impl FilterSpec {
    /// The first `P()` slot of parameter `key`.
    pub fn slot(&self, key: &str) -> Option<usize> {
        let mut slot = 0;
        for p in self.params {
            if p.key == key {
                return Some(slot);
            }
            slot += slots(&p.kind);
        }
        None
    }

    /// NPR_VARIANT with these parameter values (0 without `variant_by`).
    pub fn variant(&self, params: &[f32]) -> u32 {
        let (mut v, mut stride) = (0, 1);
        for key in self.variant_by {
            let (Some(slot), Some(spec)) =
                (self.slot(key), self.params.iter().find(|p| p.key == *key))
            else {
                continue;
            };
            let ParamKind::Choice { options, .. } = spec.kind else {
                continue;
            };
            v += params[slot] as u32 * stride;
            stride *= options.len() as u32;
        }
        v
    }

    /// NPR_RADIUS with these parameter values (0: none declared; the
    /// shader's own sep_radius then counts, as in user filters).
    pub fn radius(&self, params: &[f32]) -> u32 {
        self.radius.map_or(0, |r| {
            let v = r.of.iter().fold(r.factor, |v, key| {
                v * self.slot(key).map_or(1.0, |s| params[s])
            });
            (v.ceil() as u32).min(r.max)
        })
    }

    /// Passes per iteration with these parameter values.
    pub fn passes(&self, params: &[f32]) -> u32 {
        match self.subpasses_by {
            Some((key, counts)) => {
                let choice = self.slot(key).map_or(0, |s| params[s] as usize);
                counts[choice.min(counts.len() - 1)]
            }
            None => self.subpasses,
        }
    }
}

/// Float slots a parameter occupies in the shader's `P()` array.
pub fn slots(kind: &ParamKind) -> usize {
    match kind {
        ParamKind::Color(_) => 3,
        _ => 1,
    }
}

/// Push-constant parameter slots available to a filter.
pub const MAX_SLOTS: usize = 16;
