"""Engines that stand in for the arm: physics simulation of the closed loop.

:mod:`qpredund.simulation` integrates ``q += qd dt`` itself (the kinematic engine). This package
holds the physics engine, MuJoCo (:mod:`.mujoco_engine`, the model it builds in
:mod:`.mujoco_model`; the optional extra ``qpredund[mujoco]``, imported lazily so that the core
never needs it), and what it records per run (:mod:`.record`, no MuJoCo import).
"""
