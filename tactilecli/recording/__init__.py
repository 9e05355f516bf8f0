"""tactilecli.recording"""
