"""VDA 5050 2.1: orders from plans, validation, an MQTT master and simulated vehicles (issue 14).

>>> from agvplan.vda5050.config import plan_fleet_file  # doctest: +SKIP
"""
