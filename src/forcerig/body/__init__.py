"""Stages 14-16: the body. Orientation and body plan (:func:`forcerig.body.plan.find_body`), joint
roles (:mod:`forcerig.body.roles`, light: the add-on and the command line read it without
loading the numerical stages), anatomical placement and bone names."""
