"""Tests of artmap.perception."""
