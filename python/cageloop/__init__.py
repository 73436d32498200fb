"""cageloop"""
