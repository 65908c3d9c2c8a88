"""Bags: reading them back (``read``), what the recorder needs to write them (``write``) and
its loss accounting (``loss``).
"""
