"""solid"""
