"""The hand config, read once: ``HandConfig`` and its typed sections (docs/model.md, docs/play.md).

One module per section (fingers and joints, couplings, servos, bus, safety, calibration, retarget)
and ``handconfig`` on top; every rule for a section lives in its module, every error is one
``FILE:LINE`` line. Each layer builds its part from its own section: the model from the joints and
couplings, the mapping from the servos, ``open_bus`` from the bus and the servos' wiring, the safety
policy from the safety section, teleop's retargeting from the retarget section.

May import only formats (and errors, names); every layer from the model up may import it."""
