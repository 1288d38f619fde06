"""Bending stiffness and elastic modulus from force and curvature (2019 Eq 2; 2018 Eqs 3-4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.validation import array, FloatArray, non_negative, positive

#: Curvatures below this (1/m) are too small to divide by: noise would dominate K_b.
MIN_CURVATURE = 0.3


def bending_stiffness(
    radius: float, force: float, curvature: float, min_curvature: float = MIN_CURVATURE
) -> float:
    """K_b = r F / kappa in N m^2 (2019 Eq 2, 2018 Eq 3)."""
    radius = positive('radius', radius, 'm')
    force = non_negative('force', force, 'N')
    curvature = positive('curvature', curvature, '1/m')
    if curvature < min_curvature:
        raise ValueError(
            f'curvature {curvature:.3g} 1/m is below {min_curvature:g} 1/m: too small to divide by'
        )
    return radius * force / curvature


def second_moment_solid(radius: float) -> float:
    """I = pi r^4 / 4 (m^4) of a solid circular section."""
    radius = positive('radius', radius, 'm')
    return math.pi * radius**4 / 4.0


def second_moment_hollow(outer_radius: float, inner_radius: float) -> float:
    """I = pi (ro^4 - ri^4) / 4 (m^4) of a tube, such as the 2018 polyethylene foam cylinder."""
    outer_radius = positive('outer_radius', outer_radius, 'm')
    inner_radius = non_negative('inner_radius', inner_radius, 'm')
    if inner_radius >= outer_radius:
        raise ValueError(
            f'inner_radius ({inner_radius:g} m) must be smaller than '
            f'outer_radius ({outer_radius:g} m)'
        )
    return math.pi * (outer_radius**4 - inner_radius**4) / 4.0


def elastic_modulus(bending_stiffness: float, second_moment: float) -> float:
    """E = K_b / I in Pa (2018 Eq 4)."""
    bending_stiffness = non_negative('bending_stiffness', bending_stiffness, 'N m^2')
    second_moment = positive('second_moment', second_moment, 'm^4')
    return bending_stiffness / second_moment


@dataclass(frozen=True)
class SampleStatistics:
    mean: float
    std: float  # sample standard deviation (n - 1)
    ci95: (
        float  # half width of the 95 % confidence interval of the mean (Student t); inf for n = 1
    )
    count: int


def sample_statistics(samples: Sequence[float] | FloatArray) -> SampleStatistics:
    """Mean, std and 95 % confidence half-width of the mean (2019 §V-B: mean +/- std)."""
    values = array('samples', samples, '(sample units)')
    count = int(values.size)
    mean = float(values.mean())
    if count == 1:
        return SampleStatistics(mean=mean, std=0.0, ci95=math.inf, count=1)
    std = float(values.std(ddof=1))
    return SampleStatistics(mean=mean, std=std, ci95=ci95_half_width(std, count), count=count)


def ci95_half_width(std: float, count: int) -> float:
    """
    Half width of the 95 % confidence interval of a mean: t(0.975, n - 1) std / sqrt(n).

    ``std`` is the sample standard deviation (n - 1) of ``count`` samples; inf for one sample
    (a learned model states only K_b, its std and n, and this gives its interval back).
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f'count must be an integer >= 1 (samples), got {count!r}')
    std = non_negative('std', std, '(sample units)')
    if count == 1:
        return math.inf
    return t975(count - 1) * std / math.sqrt(count)


#: Student's t 97.5 % quantiles for 1 to 120 degrees of freedom, scipy.special.stdtrit's values
#: (the function scipy.stats.t.ppf calls) to the last bit: a learner's or a replay's interval
#: without the quarter second scipy.special takes to import (a test holds them to scipy's).
T975_TABLE = (
    12.706204736174694, 4.302652729749462, 3.1824463052837078, 2.7764451051977934,
    2.5705818356363146, 2.4469118511449786, 2.364624251592784, 2.306004135204166,
    2.262157162798205, 2.228138851986274, 2.200985160091639, 2.1788128296672284,
    2.1603686564627913, 2.144786687917804, 2.131449545559776, 2.1199052992212546,
    2.1098155778333156, 2.1009220402410382, 2.0930240544083087, 2.085963447265864,
    2.0796138447276795, 2.0738730679040254, 2.0686576104190486, 2.0638985616280245,
    2.0595385527532972, 2.0555294386428735, 2.0518305164802846, 2.0484071417952454,
    2.045229642132703, 2.0422724563012378, 2.039513446396408, 2.0369333434601016,
    2.0345152974493383, 2.0322445093177186, 2.030107928250343, 2.0280940009804502,
    2.0261924630291093, 2.0243941639119694, 2.022690920036761, 2.021075390306273,
    2.019540970441376, 2.0180817028184443, 2.016692199227824, 2.0153675744437636,
    2.014103388880846, 2.012895598919429, 2.0117405137297655, 2.010634757624232,
    2.0095752371292392, 2.008559112100761, 2.007583770315836, 2.006646805061688,
    2.0057459953178687, 2.0048792881880564, 2.0040447832891455, 2.003240718847872,
    2.002465459291007, 2.0017174841452356, 2.000995378088267, 2.0002978220142604,
    1.999623584994939, 1.9989715170333788, 1.998340542520741, 1.997729654317693,
    1.9971379083920038, 1.9965644189523117, 1.996008354025296, 1.9954689314298435,
    1.9949454151072374, 1.994437111771186, 1.9939433678456255, 1.9934635666618719,
    1.992997125889855, 1.992543495180932, 1.9921021540022417, 1.9916726096446642,
    1.9912543953883846, 1.9908470688116906, 1.9904502102301285, 1.990063421254446,
    1.9896863234569029, 1.989318557136572, 1.9889597801751624, 1.9886096669757083,
    1.9882679074772216, 1.98793420623902, 1.9876082815890708, 1.9872898648311692,
    1.986978699506281, 1.9866745407037683, 1.9863771544186177, 1.98608631695113,
    1.9858018143458227, 1.985523441866604, 1.9852510035054978, 1.984984311522457,
    1.9847231860139845, 1.9844674545084815, 1.9842169515864174, 1.9839715185235518,
    1.983731002955606, 1.9834952585628793, 1.9832641447734565, 1.9830375264837259,
    1.9828152737950475, 1.9825972617655006, 1.9823833701756908, 1.982173483307727,
    1.9819674897364825, 1.981765282132372, 1.9815667570749007, 1.9813718148763053,
    1.981180359414661, 1.9809922979758567, 1.9808075411039094, 1.9806260024590894,
    1.9804475986834025, 1.980272249272974, 1.9800998764569397, 1.9799304050824402,
)


def t975(dof: int) -> float:
    """Student's t 97.5 % quantile for ``dof`` degrees of freedom (scipy's, tabulated to 120)."""
    if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise ValueError(f'dof must be an integer >= 1 (degrees of freedom), got {dof!r}')
    if dof <= len(T975_TABLE):
        return T975_TABLE[dof - 1]
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))
