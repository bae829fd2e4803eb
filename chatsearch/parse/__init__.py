"""Parsing typed sentences into observations (llama.cpp and rule-based parsers)."""
