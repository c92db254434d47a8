"""ISO/TS 15066 safe speed from the collision force limit (section 2.1, Eq 1; ISO/TS 15066 Annex A).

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


def robot_mass(m_R, payload_kg=0.0, readings: Readings = DEFAULT_READINGS):
    """The robot-side mass (kg) of the collision: the reflected mass m_R, plus the payload (kg) under
    the reading payload_in_effective_mass (ISO/TS 15066 Annex A, Eq A.4: m_R = M/2 + m_L)."""
    return m_R + payload_kg if readings.payload_in_effective_mass and payload_kg else m_R


def safe_speed(m_R, reg: BodyRegion, readings: Readings = DEFAULT_READINGS, payload_kg=0.0):
    """Largest relative speed (m/s) whose collision force stays within the region's limit; the payload
    (kg) counts only under the reading payload_in_effective_mass."""
    m = robot_mass(m_R, payload_kg, readings)
    return reg.force_limit(readings.contact) / (reg.k * effective_mass(m, reg.m_H, readings)) ** 0.5
