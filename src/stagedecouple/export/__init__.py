"""Controller code and coefficients for a real-time target (``stagedecouple export``).

:mod:`~stagedecouple.export.sos` turns the sampled parts of Fig. 9 (c1, c2 and
the force split, each by Tustin, as the simulation samples them) into
second-order sections; :mod:`~stagedecouple.export.controller` gathers them into
one :class:`~stagedecouple.export.controller.SampledController` and its
``controller.json``; :mod:`~stagedecouple.export.ccode` writes it as C99.
"""
