"""The body (stages 14-16 of :func:`forcerig.rig`): orientation and body plan (:mod:`.plan`,
:mod:`.orient`), the roles every convention maps to (:mod:`.roles`, :mod:`.names`), anatomical
placement (:mod:`.limbs`, :mod:`.anatomy`, :mod:`.placing`, :mod:`.tables`) and bone names
and frames (:mod:`.names`, :mod:`.frames`)."""
