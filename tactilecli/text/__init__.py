"""tactilecli.text"""
