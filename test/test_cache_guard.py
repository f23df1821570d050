"""numba's cached code is dropped when what it was compiled from changed (physics/layout.py).

numba re-checks only the file that defines a function, while compiled code embeds what it
calls: the physics sources for everything (:func:`source_digest`), and for compiled code
outside the physics package its sibling modules too (the driver's loop calls
``driver/interp.py``, and so does the trace report). :func:`cache_stamp` is what a
cache folder's stamp must equal for its code to be kept.
"""

import pathlib

from vehicle_longdyn.physics import layout

PHYSICS = pathlib.Path(layout.__file__).resolve().parent


def test_physics_folders_are_stamped_with_the_physics_sources():
    digest = layout.source_digest()
    assert layout.cache_stamp(PHYSICS) == digest
    assert layout.cache_stamp(PHYSICS / 'tyres') == digest      # a sub-package: the same
    assert layout.cache_stamp(PHYSICS, 'x' * 64) == 'x' * 64     # a known digest is used


def test_another_folder_s_stamp_follows_each_of_its_modules(tmp_path):
    """A folder outside the physics package: its stamp moves when any of its modules
    changes, is added or renamed (not when another file does), and with the physics."""
    (tmp_path / 'loop.py').write_text('def loop():\n    return lookup()\n')
    (tmp_path / 'interp.py').write_text('def lookup():\n    return 1\n')
    (tmp_path / 'notes.txt').write_text('a')
    physics = layout.source_digest()
    first = layout.cache_stamp(tmp_path, physics)
    assert first != physics and layout.cache_stamp(tmp_path) == first
    stamps = {first}
    (tmp_path / 'notes.txt').write_text('b')
    assert layout.cache_stamp(tmp_path, physics) == first
    (tmp_path / 'interp.py').write_text('def lookup():\n    return 2\n')
    stamps.add(layout.cache_stamp(tmp_path, physics))
    (tmp_path / 'extra.py').write_text('')
    stamps.add(layout.cache_stamp(tmp_path, physics))
    (tmp_path / 'extra.py').rename(tmp_path / 'other.py')
    stamps.add(layout.cache_stamp(tmp_path, physics))
    stamps.add(layout.cache_stamp(tmp_path, '0' * 64))
    assert len(stamps) == 5


def test_the_driver_s_folder_covers_its_interpolation_module():
    driver = PHYSICS.parent / 'driver'
    assert (driver / 'interp.py').is_file()
    assert layout.cache_stamp(driver) != layout.source_digest()
