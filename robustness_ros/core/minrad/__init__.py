"""minrad"""
