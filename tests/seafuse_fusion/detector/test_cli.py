"""`seafuse detect` argument parsing: the image size option."""

import argparse

import pytest

from seafuse_fusion.detector.cli import add_parser, image_size


def test_image_size_parses_width_by_height_and_refuses_anything_else():
    assert image_size("320x240") == (320, 240) and image_size("160X120") == (160, 120)
    for bad in ("320", "320x", "x240", "320x240x3", "-320x240", "4x4", "320 x 240"):
        with pytest.raises(argparse.ArgumentTypeError):
            image_size(bad)


def test_train_takes_the_image_size_option():
    parser = argparse.ArgumentParser()
    add_parser(parser)
    args = parser.parse_args(["train", "--out", "out/x.pt", "--image-size", "320x240"])
    assert args.image_size == (320, 240)
    assert parser.parse_args(["train", "--out", "out/x.pt"]).image_size is None


def test_train_takes_the_radar_value_channel_option():
    parser = argparse.ArgumentParser()
    add_parser(parser)
    assert parser.parse_args(["train", "--out", "x.pt"]).value_channel is None  # the profile's
    assert parser.parse_args(["train", "--out", "x.pt", "--value-channel", "both"]).value_channel == "both"
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--out", "x.pt", "--value-channel", "intensity"])
