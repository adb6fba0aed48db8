"""The parts of :class:`studio.application.Application`, one job each.

* :mod:`studio.engine.config`: configuration stages, errors, joint-limit settings;
* :mod:`studio.engine.levels`: where each CC's rows live in the priority levels;
* :mod:`studio.engine.estimation`: the estimator of the uncertain bodies and its links to
  the VKCs;
* :mod:`studio.engine.edits`: structural edits of a configured, running application.
"""
