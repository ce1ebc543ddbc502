//! The filters, declared. Adding one = a GLSL body in `glsl/filters/` plus an
//! entry here naming its parameters (in the order the body reads them as
//! `P(0)`, `P(1)`, ...; a colour takes three slots).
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
}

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
    },
    FilterSpec {
        name: "snn",
        summary: "symmetric nearest neighbour: flat, edge-keeping 'oil paint' regions",
        params: &[],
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
            ParamSpec {
                key: "background",
                kind: ParamKind::Choice {
                    options: &["image", "white", "paper"],
                    default: 0,
                },
                doc: "what non-edge pixels show",
            },
        ],
    },
    FilterSpec {
        name: "thicken",
        summary: "a pixel with more than one black neighbour turns black",
        params: &[],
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
    },
];

pub fn find(name: &str) -> Option<&'static FilterSpec> {
    FILTERS.iter().find(|f| f.name == name)
}

pub fn names() -> Vec<&'static str> {
    FILTERS.iter().map(|f| f.name).collect()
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
