"""Lifelong operation: tasks arriving all the time, assigned and served by a fleet (issue 13).

:mod:`~agvplan.lifelong.problem` reads League of Robot Runners problems; the engine
(:mod:`~agvplan.lifelong.engine`) simulates them in unit steps with PIBT and a task assigner;
:mod:`~agvplan.lifelong.adg` executes planned paths under delays through an action dependency
graph; :mod:`~agvplan.lifelong.lorr` plugs the engine into the Start-Kit's official simulator;
:mod:`~agvplan.lifelong.terminal` runs the container terminal for hours.
"""
