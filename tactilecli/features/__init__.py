"""tactilecli.features"""
