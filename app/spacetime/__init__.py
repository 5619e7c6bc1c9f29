"""TODO may import"""
