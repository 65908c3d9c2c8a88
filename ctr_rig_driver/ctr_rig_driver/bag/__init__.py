"""Bags: reading them back (``read``), and what the recorder needs to write them (``write``)."""
