"""The built-in database's face: a parametric neutral face and FACS action-unit fields.

Everything here is authored for crowdface from anatomical and FACS descriptions
(Ekman, Friesen & Hager, *FACS Manual*, 2002); no coordinates are taken from a dataset.
The mean proportions (``SHAPE_PARAMS``: a dozen ratios such as eye spacing or mouth
width over face height) were set to agree with the canonical neutral face of py-feat
(Cheong et al., 2023); ``tests/test_builtin.py`` checks the agreement (similarity-
aligned RMS under 5 % of the eye-corner distance) without the coordinates being copied.
Coordinates are in *face units*: the face is about 1 unit tall from the top of the
brows to the chin, x is centred on the nose, y is down and 0 at the eye-corner line.
The iBUG 68-point layout is used, 0-based: 0-16 jaw (image left to right), 17-21 right
brow (image left, outer to inner), 22-26 left brow (inner to outer), 27-30 nose
bridge, 31-35 nostrils, 36-41 right eye (36 outer corner), 42-47 left eye (45 outer
corner), 48-59 outer lips (48 and 54 corners), 60-67 inner lips.

Action-unit fields are displacements at full intensity (FACS "E"), in face units, so
they scale with each subject's face size. Expressions are sums of weighted fields; the
blink (AU45) is applied separately because it closes the lids whatever else they do.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import convolve1d

from sim.data.replay import ReplayedNormals
from sim.data.sequence import N_LANDMARKS

#: Per-subject proportion parameters: name -> (mean, standard deviation), face units.
SHAPE_PARAMS: dict[str, tuple[float, float]] = {
    "face_width": (0.500, 0.020),  # half-width of the face at the jaw top (points 0, 16)
    "jaw_width": (1.000, 0.050),  # lower-jaw width relative to the mean jaw
    "eye_spacing": (0.229, 0.009),  # half-distance between the eye centres
    "eye_width": (0.187, 0.009),
    "eye_height": (0.060, 0.006),
    "brow_height": (0.164, 0.012),  # top of the brow arch above the eye line
    "nose_length": (0.265, 0.015),  # eye line to the nose tip
    "mouth_width": (0.190, 0.012),  # half-width, corner to centre
    "mouth_y": (0.497, 0.015),  # eye line to the mouth corners
    "chin_y": (0.834, 0.020),  # eye line to the chin
}
PARAM_NAMES: tuple[str, ...] = tuple(SHAPE_PARAMS)

#: Action units with a displacement field that the AU basis (``sim.rig``) fits, in
#: field order.
AU_CODES: tuple[int, ...] = (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 16, 20, 23, 24, 25, 26)
#: Action units the database shows that the AU basis has no column for (none now: AU24,
#: the lip pressor, became fittable once its field was told from AU23's by the
#: narrowing). Their fields would follow ``AU_CODES``' (``au_fields(unfitted=True)``).
UNFITTED_AUS: tuple[int, ...] = ()
#: Every field of the generator, in field order.
DB_AU_CODES: tuple[int, ...] = AU_CODES + UNFITTED_AUS
AU_INDEX: dict[int, int] = {au: i for i, au in enumerate(DB_AU_CODES)}

# Landmark index groups (image-left member first in each mirrored pair).
JAW = np.arange(0, 17)
BROW_R, BROW_L = np.arange(17, 22), np.arange(26, 21, -1)  # both outer -> inner
EYE_UPPER = np.array([37, 38, 44, 43])  # mirrored: 37<->44, 38<->43
EYE_LOWER = np.array([41, 40, 46, 47])  # below 37, 38, 44, 43 respectively
NOSTRILS = np.arange(31, 36)
MOUTH_CORNERS = np.array([48, 54])
INNER_CORNERS = np.array([60, 64])
UPPER_LIP = np.array([49, 50, 51, 52, 53])
LOWER_LIP = np.array([59, 58, 57, 56, 55])  # image left to right
UPPER_INNER = np.array([61, 62, 63])
LOWER_INNER = np.array([67, 66, 65])  # image left to right


def default_params() -> np.ndarray:
    """Mean face proportions, shape (P,), in ``PARAM_NAMES`` order."""
    return np.array([m for m, _ in SHAPE_PARAMS.values()])


def sample_params(rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw ``n`` subjects' proportions, shape (n, P): normal, clipped to 2.5 sd."""
    return params_from(rng.standard_normal((n, len(SHAPE_PARAMS))))


def params_from(z: np.ndarray) -> np.ndarray:
    """Proportions (n, P) from standard normal draws ``z`` (n, P) (``sample_params``)."""
    mean = default_params()
    sd = np.array([s for _, s in SHAPE_PARAMS.values()])
    return mean + np.clip(z, -2.5, 2.5) * sd


def neutral_face(params: np.ndarray) -> np.ndarray:
    """Build neutral faces from proportions.

    Parameters
    ----------
    params : ndarray, shape (n, P)
        Rows of ``PARAM_NAMES`` values (see ``sample_params``).

    Returns
    -------
    ndarray, shape (n, 68, 2)
        Neutral landmarks in face units (x centred, y down, eye line at 0).
    """
    p = np.atleast_2d(np.asarray(params, dtype=np.float64))
    n = p.shape[0]
    g = {name: p[:, i : i + 1] for i, name in enumerate(PARAM_NAMES)}  # each (n, 1)
    pts = np.zeros((n, N_LANDMARKS, 2))

    # Jaw: from the jaw top (on the eye line) round the chin: the upper points run
    # nearly straight down, the lower ones curve in towards the chin.
    theta = np.linspace(0.0, np.pi, 17)[None, :]  # 0 = image-left top, pi = image-right top
    down = np.sin(theta)  # 0 at the jaw top, 1 at the chin
    across = np.sign(np.cos(theta)) * np.abs(np.cos(theta)) ** 0.75
    width = g["face_width"] * (1.0 + (g["jaw_width"] - 1.0) * down**2)
    pts[:, JAW, 0] = -width * across
    pts[:, JAW, 1] = g["chin_y"] * down**1.15

    # Brows: an arch from near the face edge to above the inner eye corner.
    inner_x = 0.4 * g["eye_spacing"]
    outer_x = g["eye_spacing"] + 0.5 * g["eye_width"] + 0.115
    along = np.array([1.0, 0.81, 0.535, 0.256, 0.0])[None, :]  # 17..21
    sag = np.array([0.080, 0.016, 0.0, 0.016, 0.051])[None, :]  # below the arch top
    brow_x = inner_x + along * (outer_x - inner_x)
    brow_y = -g["brow_height"] + sag
    pts[:, BROW_R, 0], pts[:, BROW_R, 1] = -brow_x, brow_y
    pts[:, BROW_L, 0], pts[:, BROW_L, 1] = brow_x, brow_y

    # Eyes: corners on the eye line, lids as almonds (the lower lid a little flatter).
    ex = g["eye_spacing"] + g["eye_width"] * np.array([-0.5, -1 / 6, 1 / 6, 0.5])[None, :]
    eh = g["eye_height"]
    right = -ex[:, ::-1]  # x of 36 37 38 39 (outer -> inner, image left)
    pts[:, [36, 37, 38, 39], 0] = right
    pts[:, [41, 40], 0] = right[:, [1, 2]]
    pts[:, [42, 43, 44, 45], 0] = ex
    pts[:, [47, 46], 0] = ex[:, [1, 2]]
    pts[:, [36, 39, 42, 45], 1] = 0.0
    pts[:, EYE_UPPER, 1] = -0.55 * eh
    pts[:, EYE_LOWER, 1] = 0.45 * eh

    # Nose: bridge from between the eyes to the tip, the nostril base below it.
    nl = g["nose_length"]
    pts[:, 27:31, 0] = 0.0
    pts[:, 27:31, 1] = -0.005 + (nl + 0.005) * np.array([0.0, 1 / 3, 2 / 3, 1.0])[None, :]
    wing = 0.104 * (1.0 + 1.5 * (nl - 0.265))
    pts[:, NOSTRILS, 0] = wing * np.array([-1.0, -0.5, 0.0, 0.5, 1.0])[None, :]
    pts[:, NOSTRILS, 1] = nl + np.array([0.062, 0.085, 0.094, 0.085, 0.062])[None, :]

    # Mouth: closed, corners on mouth_y, a cupid's bow on the upper lip.
    mw, my = g["mouth_width"], g["mouth_y"]
    pts[:, MOUTH_CORNERS, 0], pts[:, MOUTH_CORNERS, 1] = mw * np.array([-1.0, 1.0]), my
    ux = np.array([-0.62, -0.24, 0.0, 0.24, 0.62])[None, :]
    pts[:, UPPER_LIP, 0] = mw * ux
    pts[:, UPPER_LIP, 1] = my - np.array([0.022, 0.033, 0.027, 0.033, 0.022])[None, :]
    lx = np.array([-0.60, -0.27, 0.0, 0.27, 0.60])[None, :]
    pts[:, LOWER_LIP, 0] = mw * lx
    pts[:, LOWER_LIP, 1] = my + np.array([0.046, 0.072, 0.080, 0.072, 0.046])[None, :]
    pts[:, INNER_CORNERS, 0], pts[:, INNER_CORNERS, 1] = mw * np.array([-0.84, 0.84]), my
    ix = np.array([-0.40, 0.0, 0.40])[None, :]
    pts[:, UPPER_INNER, 0] = mw * ix
    pts[:, UPPER_INNER, 1] = my + np.array([0.004, 0.003, 0.004])[None, :]
    pts[:, LOWER_INNER, 0] = mw * ix
    pts[:, LOWER_INNER, 1] = my + np.array([0.010, 0.012, 0.010])[None, :]
    return pts


def asymmetry(rng: np.random.Generator, neutral: np.ndarray) -> np.ndarray:
    """Small per-subject departures from mirror symmetry (no real face is symmetric).

    Parameters
    ----------
    rng : numpy.random.Generator
    neutral : ndarray, shape (n, 68, 2)
        Symmetric neutral faces, face units.

    Returns
    -------
    ndarray, shape (n, 68, 2)
        Offsets to add: one eye and one brow a little higher than the other, the mouth
        a little tilted, and a landmark-level irregularity of about 0.3 px.
    """
    n = neutral.shape[0]
    out = rng.normal(0.0, 0.0015, (n, N_LANDMARKS, 2))
    eye, brow, mouth = (rng.normal(0.0, sd, (n, 1)) for sd in (0.004, 0.006, 0.004))
    out[:, 36:42, 1] += eye / 2
    out[:, 42:48, 1] -= eye / 2
    out[:, 17:22, 1] += brow / 2
    out[:, 22:27, 1] -= brow / 2
    out[:, 48:68, 1] += mouth * neutral[:, 48:68, 0] / 0.19
    return out


#: Real people vary about twice as much as ``SHAPE_PARAMS``' spreads (mean pairwise
#: aligned RMS about 0.07 IOD against 0.03): ``sample_neutrals`` scales them by this.
REAL_SPREAD = 2.04
#: Real brows sit higher above the eyes than the mean face's (py-feat's canonical
#: face is a mean, brows 0.26 IOD; tracked people 0.26-0.35): faces are drawn with
#: their brows this much higher, face units.
BROW_LIFT = 0.02
MOUTH = np.arange(48, 68)
#: Nose tip to mouth corners, at least (face units): nostrils 0.094 below the tip, the
#: upper lip 0.033 above the corners, a philtrum of 0.063 between.
MIN_NOSE_TO_MOUTH = 0.19


#: Standard deviations of the per-face asymmetry offsets ``real_asymmetry`` draws, in
#: draw order: name -> (sd, shape after the face axis).
_ASYMMETRY_DRAWS: tuple[tuple[str, float, tuple[int, ...]], ...] = (
    ("noise", 0.009, (N_LANDMARKS, 2)),
    ("eye", 0.018, (1,)),
    ("brow", 0.030, (1,)),
    ("mouth", 0.006, (1,)),
    ("chin", 0.030, (1,)),
    ("nose", 0.011, (1,)),
    ("corner", 0.006, (2, 2)),  # (image left|right, xy)
    ("eye_scale", 0.06, (1, 1)),
    ("arch", 0.012, (1,)),
    ("lip", 0.004, (12,)),  # outer lip thickness, y only
)


def asymmetry_draws(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """The random part of ``real_asymmetry`` for ``n`` faces, drawn in its fixed order.

    Returns name -> float64 array ``(n, *shape)`` (``_ASYMMETRY_DRAWS``); the same values
    as ``rng.normal(0, sd, shape)`` one after the other (drawn standard and scaled in
    place: the same bits, without a (n, 68, 2) temporary).
    """
    out = {}
    for name, sd, shape in _ASYMMETRY_DRAWS:
        z = rng.standard_normal((n, *shape))
        z *= sd
        out[name] = z
    return out


def real_asymmetry(rng: np.random.Generator, neutral: np.ndarray) -> np.ndarray:
    """Departures from mirror symmetry as large as real faces' (about 0.04 IOD).

    Parameters
    ----------
    rng : numpy.random.Generator
    neutral : ndarray, shape (n, 68, 2)
        Symmetric neutral faces, face units.

    Returns
    -------
    ndarray, shape (n, 68, 2)
        Offsets: one eye and brow higher, the mouth tilted, chin and nose off the
        midline, a landmark-level irregularity outside the mouth, and a mouth that
        deforms smoothly (each corner on its own, the lips following by their distance
        from the midline, inner and outer lines alike) so that the inner lip line of a
        closed mouth never crosses the outer one or itself.
    """
    draws = asymmetry_draws(rng, neutral.shape[0])
    return apply_asymmetry(draws, neutral, draws.pop("noise"))


def apply_asymmetry(
    draws: dict[str, np.ndarray], neutral: np.ndarray, out: np.ndarray
) -> np.ndarray:
    """``real_asymmetry``'s offsets from its draws: ``out`` (n, 68, 2), the landmark
    noise, becomes the offsets (in place); ``draws`` hold the other values, (n, ...)
    rows for the same faces as ``neutral`` (n, 68, 2)."""
    # Contours stay smooth: the jaw's irregularity varies slowly along it, the nose
    # bridge stays straight, nostrils and eyes keep their shape.
    kernel = np.array([1.0, 2.0, 3.0, 2.0, 1.0])
    out[:, JAW] = convolve1d(out[:, JAW], kernel / np.sqrt((kernel**2).sum()), axis=1)
    out[:, 27:31] *= 0.2
    out[:, 31:36] *= 0.4  # the nostril line keeps its curve
    out[:, 36:48] *= 0.45
    eye, brow, mouth, chin, nose = (draws[k] for k in ("eye", "brow", "mouth", "chin", "nose"))
    corner = draws["corner"]  # (face, image left|right, xy)
    # One eye a little larger, one brow more arched than the other.
    eye_scale = draws["eye_scale"]
    arch = draws["arch"]
    for eye_idx, sign in ((np.arange(36, 42), 1.0), (np.arange(42, 48), -1.0)):
        rel = neutral[:, eye_idx] - neutral[:, eye_idx].mean(1, keepdims=True)
        out[:, eye_idx] += sign * eye_scale / 2 * rel
    out[:, [18, 19, 20], 1] -= arch / 2
    out[:, [23, 24, 25], 1] += arch / 2
    lip = draws["lip"].copy()
    half = (neutral[:, 54, 0] - neutral[:, 48, 0])[:, None] / 2  # (n, 1)
    u = np.clip(neutral[:, MOUTH, 0] / half, -1.0, 1.0)  # -1 left corner .. +1 right
    out[:, MOUTH] = (
        np.clip(-u, 0.0, 1.0)[..., None] * corner[:, None, 0]
        + np.clip(u, 0.0, 1.0)[..., None] * corner[:, None, 1]
    )
    edge = np.array([0, 6])  # the corners keep their place on the outer line
    lip[:, edge] = 0.0
    out[:, 48:60, 1] += lip
    out[:, 36:42, 1] += eye / 2
    out[:, 42:48, 1] -= eye / 2
    out[:, 17:22, 1] += brow / 2
    out[:, 22:27, 1] -= brow / 2
    out[:, MOUTH, 1] += mouth * neutral[:, MOUTH, 0] / 0.19
    down = np.clip(neutral[:, :, 1] / 0.834, 0.0, 1.0)  # 0 at the eye line, 1 at the chin
    out[:, :, 0] += chin * down**2
    out[:, 27:31, 0] += nose * np.array([0.0, 1 / 3, 2 / 3, 1.0])  # the bridge bends, straight
    out[:, 31:36, 0] += nose
    return out


def mean_neutral() -> np.ndarray:
    """The mean of ``sample_neutrals``' faces (mean proportions, brows lifted), (68, 2)."""
    face = neutral_face(default_params()[None])[0]
    face[17:27, 1] -= BROW_LIFT
    return face


def sample_neutrals(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` neutral faces with the spread, asymmetry and brow height of real people.

    The proportions of ``sample_params`` with their spreads scaled by ``REAL_SPREAD``,
    brows raised by ``BROW_LIFT``, then ``real_asymmetry``. The one face model behind
    the built-in database's subjects and the crowd's drawn identities.

    Returns
    -------
    ndarray, shape (n, 68, 2)
        Face units (x centred, y down, eye line at 0).
    """
    draws = {"params": rng.standard_normal((n, len(SHAPE_PARAMS))), **asymmetry_draws(rng, n)}
    return neutrals_from(draws)


#: Every draw of ``sample_neutrals``, in order: name -> (sd, shape after the face axis).
NEUTRAL_DRAWS = (("params", 1.0, (len(SHAPE_PARAMS),)), *_ASYMMETRY_DRAWS)


def neutral_draws(rng: np.random.Generator, n: int, block: int) -> ReplayedNormals:
    """``sample_neutrals``' draws for ``n`` faces, replayed ``block`` faces at a time:
    ``neutrals_from(draws.block(k))`` is block ``k`` of its faces, bit for bit, and
    ``rng`` ends where ``sample_neutrals`` leaves it (nothing of size n is kept)."""
    return ReplayedNormals(rng, n, NEUTRAL_DRAWS, block)


def neutrals_from(draws: dict[str, np.ndarray]) -> np.ndarray:
    """Faces (k, 68, 2), face units, from their draws (``NEUTRAL_DRAWS`` names, each
    (k, ...)); each face depends on its own rows only, so any split gives the same bits.
    The arrays are used up (the landmark noise becomes the offsets, in place)."""
    centre = default_params()
    params = centre + (params_from(draws["params"]) - centre) * REAL_SPREAD
    # Vertical proportions go together (a long nose, a lower mouth, a lower chin), and
    # the philtrum never closes: the nostrils stay above the upper lip.
    nose, mouth, chin = (PARAM_NAMES.index(k) for k in ("nose_length", "mouth_y", "chin_y"))
    params[:, mouth] += 0.8 * (params[:, nose] - centre[nose])
    params[:, chin] += 0.8 * (params[:, mouth] - centre[mouth])
    params[:, mouth] = np.maximum(params[:, mouth], params[:, nose] + MIN_NOSE_TO_MOUTH)
    faces = neutral_face(params)
    faces[:, 17:27, 1] -= BROW_LIFT
    faces += apply_asymmetry(draws, faces, draws["noise"])
    return faces


def _set(field: np.ndarray, idx, dx, dy) -> None:
    """Set the displacement of image-left (or midline) landmarks ``idx``."""
    idx = np.atleast_1d(idx)
    field[..., idx, 0] = dx
    field[..., idx, 1] = dy


# Mirror map of the iBUG layout (image left <-> image right).
MIRROR = np.array(
    [16 - i for i in range(17)]
    + [26 - i for i in range(5)]
    + [21 - i for i in range(5)]
    + [27, 28, 29, 30, 35, 34, 33, 32, 31]
    + [45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40]
    + [54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55]
    + [64, 63, 62, 61, 60, 67, 66, 65]
)
#: Landmarks of the image-left half (the mirror images of the image-right half).
LEFT_HALF = np.array(
    [*range(0, 8), *range(17, 22), 31, 32, *range(36, 42), 48, 49, 50, 58, 59, 60, 61, 67]
)


def _symmetrise(field: np.ndarray) -> np.ndarray:
    """Make an image-left-authored field bilateral: left half mirrored onto the right."""
    field[..., MIRROR[LEFT_HALF], 0] = -field[..., LEFT_HALF, 0]
    field[..., MIRROR[LEFT_HALF], 1] = field[..., LEFT_HALF, 1]
    return field


def au_fields(neutral: np.ndarray, unfitted: bool = False) -> np.ndarray:
    """Bilateral action-unit displacement fields at full intensity.

    Parameters
    ----------
    neutral : ndarray, shape (n, 68, 2)
        Neutral faces in face units (``neutral_face``); the jaw drop follows each
        subject's jaw line.
    unfitted : bool
        Also the fields of ``UNFITTED_AUS`` (the database's), after ``AU_CODES``'.

    Returns
    -------
    ndarray, shape (n, A, 68, 2)
        Field ``AU_INDEX[au]`` of each subject, face units; A = ``len(AU_CODES)``, or
        ``len(DB_AU_CODES)`` with ``unfitted``. Authored on the image-left half and
        mirrored; midline points move in y only.
    """
    neutral = np.asarray(neutral, dtype=np.float64)
    n = neutral.shape[0]
    f = np.zeros((n, len(DB_AU_CODES), N_LANDMARKS, 2))

    def au(code: int) -> np.ndarray:
        return f[:, AU_INDEX[code]]

    # Brow points 17..21 run outer -> inner on the image-left side; +x is medial there.
    brow = BROW_R
    # AU1 inner brow raiser (frontalis, medial): inner brow up, slightly together.
    _set(au(1), brow, [0.0, 0.0, 0.002, 0.004, 0.006], [-0.004, -0.013, -0.029, -0.045, -0.056])
    _set(au(1), 38, 0.0, -0.008)  # the inner upper lid follows (the "oblique" eye)
    # AU2 outer brow raiser (frontalis, lateral): outer brow up, the arch lifts.
    _set(au(2), brow, [-0.004, -0.003, -0.002, 0.0, 0.0], [-0.048, -0.042, -0.030, -0.016, -0.006])
    # AU4 brow lowerer (corrugator, depressors): brows down and drawn together; the
    # upper lids follow a little.
    _set(au(4), brow, [0.005, 0.010, 0.018, 0.027, 0.034], [0.012, 0.020, 0.029, 0.038, 0.044])
    _set(au(4), [37, 38], 0.0, 0.007)
    # AU5 upper lid raiser: upper lids up, the eye opens wide.
    _set(au(5), [37, 38], 0.0, -0.024)
    _set(au(5), [36, 39], 0.0, -0.002)
    # AU6 cheek raiser (orbicularis oculi, orbital): lower lids and cheeks up, crow's
    # feet; the outer brow is pulled down slightly.
    _set(au(6), [41, 40], 0.0, -0.013)
    _set(au(6), 36, 0.002, -0.004)
    _set(au(6), [17, 18], 0.0, 0.008)
    _set(au(6), [1, 2, 3], [0.004, 0.006, 0.006], [-0.008, -0.012, -0.014])
    # AU7 lid tightener (orbicularis oculi, palpebral): lower lid up and straighter,
    # upper lid down a little, the eye narrows.
    _set(au(7), [41, 40], 0.0, -0.018)
    _set(au(7), [37, 38], 0.0, 0.010)
    _set(au(7), [36, 39], [0.003, -0.002], 0.0)
    # AU9 nose wrinkler: nose wings and upper lip up, the nose shortens, inner brows
    # down, lower lids up.
    _set(au(9), [31, 32], [-0.010, -0.005], -0.044)
    _set(au(9), 33, 0.0, -0.044)
    _set(au(9), [29, 30], 0.0, [-0.016, -0.030])
    _set(au(9), [49, 50, 51], 0.0, [-0.022, -0.028, -0.028])
    _set(au(9), [61, 62], 0.0, [-0.018, -0.020])
    _set(au(9), 48, 0.0, -0.008)
    _set(au(9), [19, 20, 21], [0.004, 0.008, 0.012], [0.010, 0.018, 0.026])
    _set(au(9), [37, 38], 0.0, 0.006)
    _set(au(9), [41, 40], 0.0, -0.010)
    # AU10 upper lip raiser: the upper lip rises, most beside the centre (an angular
    # upper lip), the lips part above; the corners rise a little, the nostrils widen.
    _set(au(10), [49, 50, 51], [-0.002, 0.0, 0.0], [-0.030, -0.040, -0.034])
    _set(au(10), [61, 62], 0.0, [-0.030, -0.028])
    _set(au(10), [48, 60], [-0.004, -0.004], [-0.004, -0.006])
    _set(au(10), [31, 32], [-0.006, -0.003], [-0.010, -0.006])
    # AU12 lip corner puller (zygomaticus major): corners up and out along the cheek,
    # the lips follow, the cheek bulges sideways. Sized to real smiles (py-feat tracks).
    _set(au(12), 48, -0.072, -0.066)
    _set(au(12), 60, -0.062, -0.056)
    _set(au(12), [49, 59], [-0.038, -0.042], [-0.036, -0.030])
    _set(au(12), [50, 58], [-0.016, -0.018], [-0.015, -0.011])
    _set(au(12), [61, 67], [-0.025, -0.025], [-0.022, -0.018])
    _set(au(12), [51, 57, 62, 66], 0.0, [-0.004, -0.003, -0.006, -0.004])
    _set(au(12), [3, 4, 5], [-0.006, -0.009, -0.007], [-0.009, -0.012, -0.009])
    _set(au(12), [31, 32], [-0.006, -0.003], [-0.009, -0.004])  # nasolabial fold deepens
    # AU14 dimpler (buccinator): corners tightened and pulled back: in a frontal view
    # out and a little up, the corner region flattens (contempt's one-sided smirk).
    _set(au(14), 48, -0.054, -0.030)
    _set(au(14), 60, -0.046, -0.022)
    _set(au(14), [49, 59], [-0.024, -0.022], [-0.010, -0.013])  # lips pressed at the corner
    _set(au(14), [50, 58], [-0.008, -0.008], [-0.003, -0.005])
    _set(au(14), [3, 4, 5], [-0.007, -0.012, -0.010], [-0.007, -0.008, -0.005])  # cheek
    # AU15 lip corner depressor (depressor anguli oris): corners down, the lip line
    # bends into a frown.
    _set(au(15), 48, -0.004, 0.062)
    _set(au(15), 60, -0.003, 0.052)
    _set(au(15), [49, 59], 0.0, [0.026, 0.028])
    _set(au(15), [61, 67], 0.0, 0.016)  # the inner line bends as one: it stays closed
    _set(au(15), [4, 5, 6], 0.0, [0.005, 0.010, 0.008])  # the lower cheek sags
    # AU16 lower lip depressor: lower lip down and slightly out, showing the teeth.
    # The outer lower lip moves most, its sides down and out (unlike AU25, which
    # parts the inner lip lines).
    _set(au(16), [59, 58, 57], [-0.014, -0.008, 0.0], [0.040, 0.034, 0.024])
    _set(au(16), [67, 66], [-0.004, 0.0], [0.016, 0.012])
    _set(au(16), 48, 0.0, 0.006)
    _set(au(16), [7, 8], 0.0, [0.006, 0.008])
    # AU20 lip stretcher (risorius): corners straight out, the lips flatten and thin.
    _set(au(20), 48, -0.046, 0.006)
    _set(au(20), 60, -0.040, 0.004)
    _set(au(20), [49, 59], [-0.024, -0.024], [0.006, -0.004])
    _set(au(20), [50, 58], [-0.010, -0.010], [0.008, -0.008])
    _set(au(20), [51, 57], 0.0, [0.008, -0.008])
    _set(au(20), [61, 67], -0.016, 0.0)
    _set(au(20), [4, 5, 6], [-0.006, -0.006, -0.004], 0.0)
    # AU23 lip tightener (orbicularis oris): the red of the lips narrows and thins
    # evenly along its length, and the mouth funnels slightly: the corners, inner and
    # outer alike, draw in towards the centre. The narrowing tells it from AU24.
    _set(au(23), 48, 0.032, 0.0)
    _set(au(23), 60, 0.032, 0.002)  # the inner corner stays inside the pressed outer one
    _set(au(23), [49, 59], [0.018, 0.018], [0.010, -0.012])
    _set(au(23), [50, 58], [0.008, 0.008], [0.010, -0.012])
    _set(au(23), [51, 57], 0.0, [0.007, -0.009])
    _set(au(23), [61, 67], 0.016, 0.0)
    # AU24 lip pressor (orbicularis oris): the lips pressed together and flattened: the
    # middle of each lip's red presses in most (the thicker lower lip most, the cupid's
    # bow flattens), so both outer lines straighten; the lip line widens a little. The
    # skin bulges it makes above and below the lips carry no landmark.
    _set(au(24), [49, 50, 51], 0.0, [0.002, 0.020, 0.012])
    _set(au(24), [59, 58, 57], 0.0, [-0.008, -0.034, -0.046])
    _set(au(24), 48, -0.008, 0.002)
    _set(au(24), 60, -0.008, 0.0)
    _set(au(24), [61, 67], -0.006, 0.0)
    # AU25 lips part (without the jaw): the lower lip drops, the upper one lifts a little.
    # The inner lip lines separate most; the outer lower lip follows less.
    _set(au(25), [59, 58, 57], 0.0, [0.010, 0.016, 0.018])
    _set(au(25), [67, 66], 0.0, [0.036, 0.042])
    _set(au(25), [61, 62], 0.0, [-0.010, -0.012])
    _set(au(25), [50, 51], 0.0, [-0.003, -0.004])
    # AU26 jaw drop: the mandible swings down; each jaw point drops with its distance
    # from the jaw joint, the lower lips and inner lips ride along, the corners less.
    jaw_y = neutral[:, JAW, 1]
    drop = np.clip((jaw_y - jaw_y[:, :1]) / (jaw_y[:, 8:9] - jaw_y[:, :1]), 0.0, 1.0)
    a26 = au(26)
    a26[:, JAW, 1] = 0.100 * drop**1.3
    a26[:, JAW, 0] = -0.010 * drop * np.sign(neutral[:, JAW, 0])  # the jaw narrows
    a26[:, 8, 0] = 0.0
    _set(a26, [59, 58, 57], [0.004, 0.002, 0.0], [0.078, 0.089, 0.092])
    _set(a26, [67, 66], [0.003, 0.0], [0.080, 0.085])
    _set(a26, 48, 0.008, 0.026)
    _set(a26, 60, 0.008, 0.030)
    _set(a26, [49, 50, 51], 0.0, [-0.002, -0.003, -0.003])
    _set(a26, [61, 62], 0.0, [0.002, 0.002])
    f = _symmetrise(f)
    return f if unfitted else f[:, : len(AU_CODES)]


def side_weights(neutral: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Weights that confine a field to one side of the face.

    Parameters
    ----------
    neutral : ndarray, shape (n, 68, 2)
        Neutral faces, face units.
    side : ndarray, shape (n,)
        -1 for the image-left half, +1 for the image-right half.

    Returns
    -------
    ndarray, shape (n, 68)
        1 on the chosen side, 0 on the other, ramping across the midline so the lip
        centre follows half-way.
    """
    x = np.asarray(neutral)[..., 0] * np.asarray(side, dtype=np.float64)[:, None]
    return np.clip(0.5 + x / 0.12, 0.0, 1.0)


def blink(frames: np.ndarray, amount: np.ndarray) -> np.ndarray:
    """Close the eyelids by ``amount`` (AU45), whatever the lids were doing.

    Parameters
    ----------
    frames : ndarray, shape (T, 68, 2)
        Landmarks (any units); modified in place and returned.
    amount : ndarray, shape (T,)
        0 = open, 1 = shut.

    Returns
    -------
    ndarray, shape (T, 68, 2)
        ``frames``, the upper lids moved to near the lower lids (which rise a little).
    """
    a = np.asarray(amount, dtype=frames.dtype)[:, None]
    up, lo = frames[:, EYE_UPPER, 1], frames[:, EYE_LOWER, 1]
    closed = lo - 0.15 * (lo - up)
    frames[:, EYE_UPPER, 1] = up + a * (closed - up)
    frames[:, EYE_LOWER, 1] = lo + a * 0.1 * (up - lo)
    return frames


#: EMFACS prototypes: emotion -> {AU: intensity at a full expression}. FACS intensities
#: A..E map to 0.2..1.0; contempt's AUs act on one side only.
EXPRESSIONS: dict[str, dict[int, float]] = {
    "happiness": {6: 0.8, 12: 1.0, 25: 0.8},
    "sadness": {1: 1.0, 4: 0.6, 15: 1.0},
    "surprise": {1: 1.0, 2: 1.0, 5: 0.8, 26: 1.0},
    "fear": {1: 0.9, 2: 0.7, 4: 0.6, 5: 1.0, 20: 1.0, 26: 0.55},
    "anger": {4: 1.0, 7: 1.0, 23: 0.8, 24: 0.6},
    "disgust": {9: 1.0, 10: 0.8, 15: 0.7, 16: 0.6, 25: 0.6},
    "contempt": {12: 0.6, 14: 1.0},
}
#: Action units a sample shows only sometimes: emotion -> {AU: probability}. Real
#: smiles part the lips in most but not all sequences; disgust in about half.
OPTIONAL: dict[str, dict[int, float]] = {"happiness": {25: 0.7}, "disgust": {25: 0.5}}
#: Expressions whose action units act on one side of the face only.
UNILATERAL: frozenset[str] = frozenset({"contempt"})
#: The side they act on: +1 = image right (the subject's left). One fixed side keeps
#: every sample of the label alike; mixing sides would split it into two clusters
#: whose average is a weak, two-sided smile.
UNILATERAL_SIDE = 1


def au_field(code: int, neutral: np.ndarray) -> np.ndarray:
    """One action unit's displacement field at full intensity for the given faces.

    The basis an AU solver fits against (issue 13): bilateral, face units.

    Parameters
    ----------
    code : int
        An action unit in ``AU_CODES``.
    neutral : ndarray, shape (n, 68, 2) or (68, 2)
        Neutral faces in face units.

    Returns
    -------
    ndarray, shape of ``neutral``
    """
    if code not in AU_INDEX:
        raise ValueError(f"no displacement field for AU{code} (known: {list(DB_AU_CODES)})")
    n = np.asarray(neutral, dtype=np.float64)
    fields = au_fields(n.reshape(-1, N_LANDMARKS, 2), unfitted=True)
    return fields[:, AU_INDEX[code]].reshape(n.shape)


def expression_weights(emotion: str, unfitted: bool = False) -> np.ndarray:
    """Prototype AU intensities of ``emotion``, shape (A,), in ``AU_CODES`` order.

    With ``unfitted``, shape (len(DB_AU_CODES),): the ``UNFITTED_AUS`` too (what the
    database shows); without, those are left out (what the AU basis can fit).
    """
    codes = DB_AU_CODES if unfitted else AU_CODES
    w = np.zeros(len(codes))
    for code, value in EXPRESSIONS[emotion].items():
        if code in codes:
            w[AU_INDEX[code]] = value
    return w
