//! Reduced Level 1 / Level 2 models of the on-board systems, the mission profile and the engine.
