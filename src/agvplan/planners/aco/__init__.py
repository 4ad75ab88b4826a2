"""The ant colony family on one compiled engine (:mod:`agvplan.planners.aco.engine`)."""
