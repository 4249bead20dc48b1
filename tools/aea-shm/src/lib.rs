//! iceoryx2 shared-memory services of the rig.
