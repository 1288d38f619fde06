"""Unit conversions for human-facing values; everything else in the stack is SI (REP 103)."""

from __future__ import annotations

#: One pound per square inch in pascal.
PSI = 6894.757
#: One kN mm^2 (the papers' stiffness unit) in N m^2.
KN_MM2 = 1e-3
#: One millimetre in metres.
MM = 1e-3
#: One inch in metres (exact), and one pound-force in newtons (exact: 0.45359237 kg standard
#: gravity): a testing machine set to US units writes them.
INCH = 0.0254
LBF = 4.4482216152605


def psi_to_pa(psi: float) -> float:
    return psi * PSI


def pa_to_psi(pa: float) -> float:
    return pa / PSI


def kn_mm2_to_n_m2(value: float) -> float:
    return value * KN_MM2


def n_m2_to_kn_mm2(value: float) -> float:
    return value / KN_MM2


def mm_to_m(value: float) -> float:
    return value * MM


def m_to_mm(value: float) -> float:
    return value / MM
