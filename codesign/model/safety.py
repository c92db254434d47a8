"""ISO/TS 15066 collision force and safe speed (section 2.1, Eq 1; ISO/TS 15066 Annex A).

Works on floats, numpy arrays and CasADi symbols. Units: m_R, m_H in kg, k in N/m,
speeds in m/s, forces in N. Body regions are records of the catalogue.
"""
from __future__ import annotations

from ..records.readings import DEFAULT_READINGS, Readings
from ..records.regions import BodyRegion


def effective_mass(m_R, m_H, readings: Readings = DEFAULT_READINGS):
    """Mass (kg) whose kinetic energy loads the body's spring: the ISO/TS 15066 reduced mass
    m_R m_H/(m_R + m_H), or the paper's Eq 1 term m_R^2/(m_R + m_H)."""
    if readings.collision_model == "paper_eq1":
        return m_R * m_R / (m_R + m_H)
    return m_R * m_H / (m_R + m_H)


def collision_force(m_R, speed, reg: BodyRegion, readings: Readings = DEFAULT_READINGS):
    """Peak force (N) of a collision at relative speed `speed` (m/s): F = v sqrt(k m_eff)."""
    return speed * (reg.k * effective_mass(m_R, reg.m_H, readings)) ** 0.5


def safe_speed(m_R, reg: BodyRegion, readings: Readings = DEFAULT_READINGS):
    """Largest relative speed (m/s) whose collision force stays within the region's limit."""
    return reg.force_limit(readings.contact) / (reg.k * effective_mass(m_R, reg.m_H, readings)) ** 0.5
