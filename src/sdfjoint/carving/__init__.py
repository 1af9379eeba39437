"""carving"""
