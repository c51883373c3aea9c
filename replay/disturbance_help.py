"""The ``--disturbance SPEC`` help text, in a module that imports nothing.

The command line shows it in ``--help`` before any simulation code (numba) is loaded;
:func:`flightlog.replay.disturbances.parse_spec` reads the spec it describes.
"""

SPEC_HELP = (
    "comma-separated NAME[:VALUE][@DIR]: chimney:M_S (flow along the pipe, m/s, 30%% Dryden turbulence), "
    "torque:NM (bounded random torque, |d|<=NM on roll and pitch, 0.4 NM on yaw), dryden:M_S[@FROM_DEG] (outdoor mean wind with "
    "Dryden turbulence, blowing from FROM_DEG, default 270), ground (ground effect), recirc[:C] "
    "(rotor-wash recirculation, intensity coefficient, default 1), walls (ceiling and wall effects in the pipe), none; "
    "e.g. chimney:6.5,recirc,walls,ground"
)
