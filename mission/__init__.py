"""Missions: the model and its validation (:mod:`.model`), file formats (:mod:`.formats`: QGC WPL 110,
QGroundControl .plan, our YAML), the MAVLink mission protocol client (:mod:`.client`) and the
``auv-mission`` tool (:mod:`.cli`). Example missions are in ``mission/examples/``."""
