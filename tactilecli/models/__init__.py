"""tactilecli.models"""
