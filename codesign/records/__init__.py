"""Data records: TOML files turned into frozen dataclasses (no CasADi, no model code).

arm (kinematics, published link data, body geometry), technologies (Tables 1 and 2),
motors, regions (ISO/TS 15066 Annex A), readings (the paper's ambiguities), and the
catalogue that bundles technologies, motors and regions for injection into the model.
"""
