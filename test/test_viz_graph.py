"""Graph tests of skin_viz: the viz node on the sim stack, its markers, poses and browser view."""

from __future__ import annotations

import math
import os
from pathlib import Path
import re
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from test_driver_graph import COMMANDER
from visualization_msgs.msg import Marker, MarkerArray

from skin_interfaces.msg import SegmentGeometry
from skin_model.kinematics import stack_transforms
from skin_model.units import PSI
from skin_ros.diagnostics import status_values
from skin_ros.names import DIAGNOSTICS, RobotNames, STACK_SUBJECT, status_name
from skin_testing import foxglove
from skin_testing.estimation_stack import latched_qos
from skin_testing.workspace import REPO

STACK = REPO / 'skin_bringup' / 'config' / 'stacks' / 'two_segment.yaml'
SEGMENTS = ('seg0', 'seg1')
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
CHROMIUM = Path('/usr/bin/chromium')
#: Chromium as this machine runs it headless: no GPU (WebGL by SwiftShader), nothing in the
#: background that would reach for the network.
CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
                 '--disable-background-networking', '--disable-component-update',
                 '--disable-sync', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
                 # Any host but this one is unknown, so nothing the page asks for leaves it.
                 '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1, EXCLUDE localhost']
#: The browser's page, px. Chromium renders WebGL in software here (SwiftShader), at a cost that
#: grows with the area: at 960 x 600 a frame of the viewer took 0.5-0.8 s and its start-up held
#: the page 19 s, at 640 x 400 0.1-0.5 s and 12-14 s (measured on a 2-core machine).
VIEWPORT = {'width': 640, 'height': 400}
#: Where the browser test also writes its screenshot when asked (the README's docs/viz.png).
SCREENSHOT_ENV = 'SKIN_VIZ_SCREENSHOT'
TESSERACT = Path('/usr/bin/tesseract')
#: s the viewer may take to ingest the history a late page receives before its badge is live.
CATCH_UP = 90.0


def _key(stamp) -> tuple[int, int]:
    return (stamp.sec, stamp.nanosec)


def _points(marker) -> np.ndarray:
    return np.array([(p.x, p.y, p.z) for p in marker.points])


def _command(values) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label='actuator', size=4, stride=4))
    msg.data = [float(v) for v in values]
    return msg


def start_stack(graph, config: Path, segments, **viz_params):
    graph.start('skin_driver', 'driver', name='driver',
                params={'config': str(config), 'backend': 'sim', 'seed': 3})
    estimators = {s: graph.start('skin_estimation', 'estimator', name=f'{s}_estimator',
                                 params={'config': str(config)},
                                 namespace=ROBOT.segment(s).namespace)
                  for s in segments}
    viz = graph.start('skin_viz', 'viz', name='viz',
                      params={'config': str(config), **viz_params})
    return estimators, viz


@pytest.mark.graph
def test_markers_and_tip_poses_follow_the_forward_kinematics_of_the_estimates(graph):
    estimators, viz = start_stack(graph, STACK, SEGMENTS, rate=10.0, stale_after=0.5)
    probe = graph.probe
    curvatures = {s: {} for s in SEGMENTS}
    for s in SEGMENTS:
        probe.node.create_subscription(
            Vector3Stamped, ROBOT.segment(s).curvature,
            lambda m, s=s: curvatures[s].__setitem__(_key(m.header.stamp), m), 200)
    geometries = {s: probe.collect(SegmentGeometry, ROBOT.segment(s).geometry, latched_qos())
                  for s in SEGMENTS}
    poses = {s: probe.collect(PoseStamped, ROBOT.segment(s).tip_pose, 50) for s in SEGMENTS}
    arrays = probe.collect(MarkerArray, ROBOT.markers, 50)
    # The estimators measure the geometry at rest first.
    assert probe.spin_until(lambda: all(geometries.values()), 30.0), 'no geometry measured'
    # Then bend the base about x and the top segment about y, each by one actuator (20, 15 psi: the
    # driver takes commands from anyone while nobody holds a segment; 10 Hz feeds its watchdog).
    commands = {s: probe.node.create_publisher(Float64MultiArray,
                                               ROBOT.segment(s).pressure_command, 10)
                for s in SEGMENTS}
    probe.node.create_timer(0.1, lambda: (
        commands['seg0'].publish(_command([0.0, 20.0 * PSI, 0.0, 0.0])),
        commands['seg1'].publish(_command([15.0 * PSI, 0.0, 0.0, 0.0]))))
    radius = {s: geometries[s][-1].radius for s in SEGMENTS}
    length = {s: geometries[s][-1].length for s in SEGMENTS}

    def drawn_bent():
        # The newest array drawn with the learned geometry and both segments clearly bent.
        for array in reversed(arrays[-3:]):
            tubes = {m.id: m for m in array.markers if m.ns == 'estimated'}
            if set(tubes) != {0, 1}:
                continue
            if any(abs(tubes[i].scale.x - 2.0 * radius[s]) > 1e-12
                   for i, s in enumerate(SEGMENTS)):
                continue
            samples = [curvatures[s].get(_key(tubes[i].header.stamp))
                        for i, s in enumerate(SEGMENTS)]
            if all(samples) and abs(samples[0].vector.x) > 1.0 and abs(samples[1].vector.y) > 1.0:
                return array, tubes, samples
        return None

    assert probe.spin_until(lambda: drawn_bent() is not None, 30.0), (
        f'no marker array of the bent stack: {len(arrays)} arrays, last '
        f'{[(m.ns, m.id, m.scale.x, _key(m.header.stamp)) for m in arrays[-1].markers][:6]}, '
        f'radii {radius}, curvatures {[list(curvatures[s].items())[-1] for s in SEGMENTS]}')
    array, tubes, samples = drawn_bent()
    expected = stack_transforms([(m.vector.x, m.vector.y) for m in samples],
                                [length[s] for s in SEGMENTS])
    for index, segment in enumerate(SEGMENTS):
        tube = _points(tubes[index])
        assert tube.shape == (16, 3)
        np.testing.assert_allclose(tube[-1], expected[index][:3, 3], atol=1e-12)
        np.testing.assert_allclose(tube[0], (np.eye(4) if index == 0 else expected[0])[:3, 3],
                                   atol=1e-12)
        assert tubes[index].header.frame_id == ROBOT.base_frame
        # The tip pose published for the same sample is the same transform.
        stamp = _key(tubes[index].header.stamp)
        assert probe.spin_until(
            lambda s=segment, k=stamp: any(_key(p.header.stamp) == k for p in poses[s]), 5.0)
        pose = next(p for p in poses[segment] if _key(p.header.stamp) == stamp)
        assert pose.header.frame_id == ROBOT.base_frame
        position = [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z]
        np.testing.assert_allclose(position, expected[index][:3, 3], atol=1e-12)
    # The sim's ground truth is drawn too, in its own colour, close to the estimate.
    true_tubes = {m.id: m for m in array.markers if m.ns == 'true'}
    assert set(true_tubes) == {0, 1}
    assert (true_tubes[0].color.r, true_tubes[0].color.b) != (tubes[0].color.r, tubes[0].color.b)
    gap = np.linalg.norm(_points(true_tubes[1])[-1] - _points(tubes[1])[-1])
    assert gap < 0.02, f'estimated and true tips {gap * 1e3:.1f} mm apart'
    # The pressures show on the skin: the commanded actuators are the reddest strips.
    strips = {m.id: m for m in array.markers if m.ns == 'actuators'}
    assert set(strips) == set(range(8))
    assert strips[1].color.g < strips[0].color.g - 0.2  # seg0 actuator 2 inflated
    assert strips[4].color.g < strips[5].color.g - 0.2  # seg1 actuator 1 inflated

    # The top segment's estimator stops: its markers are deleted once, the base stays drawn.
    estimators['seg1'].stop()
    before = len(arrays)

    def deleted_at():
        return next((i for i in range(before, len(arrays)) for m in arrays[i].markers
                     if (m.ns, m.id, m.action) == ('estimated', 1, Marker.DELETE)), None)

    assert probe.spin_until(lambda: deleted_at() is not None, 5.0), (
        'seg1 was not deleted when its curvature stopped')
    at = deleted_at()
    assert probe.spin_until(lambda: len(arrays) > at + 2, 5.0)
    # Deleted once; the base stays drawn.
    for later in arrays[at + 1:]:
        keys = {(m.ns, m.id): m.action for m in later.markers}
        assert ('estimated', 1) not in keys
        assert keys.get(('estimated', 0)) == Marker.ADD


def _chromium_skip_reason() -> str | None:
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is absent (make setup installs Debian's chromium as root with apt)"
    if not TESSERACT.exists():
        return f"{TESSERACT} is absent (make setup installs Debian's tesseract-ocr with apt)"
    return None


#: The viewer's top bar, px of the VIEWPORT page: the badge sits in it, left of the middle.
TOP_BAR = (0, 0, 420, 36)
#: "<n> ms latency" below a second, "<n.n> s latency" above (the viewer's own format): a number
#: with a decimal point is seconds, one without milliseconds, whatever the OCR makes of the unit.
_BADGE = re.compile(r'(\d+(?:\.\d+)?)\D{0,12}?atency')


def latency_badge(png: bytes) -> float | None:
    """
    Return the latency (s) the viewer's top bar shows, None when it shows none.

    The bar is read by tesseract (OCR) from the screenshot, enlarged 4 times and made black on
    white at three thresholds (the grey badge reads at one or another): the viewer is a canvas,
    its text is in no DOM. A badge seen whose number no threshold reads counts as infinitely late.
    """
    from io import BytesIO

    from PIL import Image, ImageOps
    import pytesseract

    bar = Image.open(BytesIO(png)).convert('L').crop(TOP_BAR)
    bar = ImageOps.autocontrast(bar.resize((bar.width * 4, bar.height * 4), Image.LANCZOS))
    seen = False
    for threshold in (170, 190, 150):
        black = bar.point(lambda v, t=threshold: 0 if v < t else 255)
        text = pytesseract.image_to_string(black, config='--psm 11').replace('\n', ' ')
        seen = seen or 'atency' in text
        match = _BADGE.search(text)
        if match is not None:
            number = match.group(1)
            return float(number) if '.' in number else float(number) * 1e-3
    return math.inf if seen else None


def _colour_pixels(png: bytes, rgb: tuple[int, int, int], tolerance: int = 24) -> int:
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert('RGB')).astype(int)
    return int(np.sum(np.all(np.abs(image - np.array(rgb)) <= tolerance, axis=2)))


def _distinct_from_background(png: bytes) -> float:
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert('RGB')).astype(int)
    colours, counts = np.unique(image.reshape(-1, 3), axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    return float(np.mean(np.any(np.abs(image - background) > 16, axis=2)))


@pytest.mark.skipif(not TESSERACT.exists(), reason=f'{TESSERACT} is absent (make setup)')
@pytest.mark.parametrize(('picture', 'latency'), [('viz_latency_19.9s.png', 19.9),
                                                   ('viz_no_latency.png', None)])
def test_the_latency_badge_reads_off_a_screenshot(picture, latency):
    # The viewer at VIEWPORT size: the top left of the README's picture before issue 26 (taken
    # at 960 x 600 while the viewer ingested a late page's history), and one once caught up.
    assert latency_badge((Path(__file__).parent / 'data' / picture).read_bytes()) == latency


@pytest.mark.graph
@pytest.mark.browser
@pytest.mark.skipif(_chromium_skip_reason() is not None, reason=str(_chromium_skip_reason()))
def test_browser_shows_the_stack_in_the_rerun_web_viewer(graph, tmp_path):
    from playwright.sync_api import sync_playwright

    from skin_viz.markers import ESTIMATED_COLOUR
    from skin_viz.rerun_view import free_port

    config = REPO / 'skin_bringup' / 'config' / 'default.yaml'
    _, viz = start_stack(graph, config, ('seg0',), rate=5.0, web=True, web_port=free_port(),
                         grpc_port=free_port())
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)

    def url():
        for array in reversed(diagnostics):
            for status in array.status:
                if status.name == status_name('viz', ROBOT.label(STACK_SUBJECT)):
                    value = status_values(status).get('web_url')
                    if value:
                        return value
        return None

    assert probe.spin_until(lambda: url() is not None, 30.0), (
        f'viz did not report its web view:\n{viz.stderr()}')
    page_url = url()
    assert page_url.startswith('http://127.0.0.1:')
    # Bent by actuator 2 once the geometry is measured at rest, so the view has a bend to show.
    geometry = probe.collect(SegmentGeometry, SEG.geometry, latched_qos())
    assert probe.spin_until(lambda: bool(geometry), 30.0), 'no geometry measured'
    commander = graph.start_python('commander', '-c', COMMANDER, '0', str(20.0 * PSI), '0', '0')
    commander.wait_for_output('commanding')
    blue = tuple(round(255 * c) for c in ESTIMATED_COLOUR[:3])
    requested: list[str] = []
    screenshot = tmp_path / 'viz.png'

    def loopback(url: str) -> bool:
        host = url.split('/')[2] if '://' in url else ''
        return not host or host.split(':')[0] in ('127.0.0.1', 'localhost')

    with tempfile.TemporaryDirectory() as profile, sync_playwright() as playwright:
        browser = playwright.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True,
            viewport=VIEWPORT)
        try:
            page = browser.new_page()
            page.on('request', lambda request: requested.append(request.url))
            page.goto(page_url)
            deadline = time.monotonic() + 150.0
            png = b''
            # The viewer is a canvas: the stack has arrived when its colour is on the screen. A
            # screenshot waits for the page's next frame, which the viewer's start-up holds back
            # (12-60 s measured here), so each may take what is left of the one deadline.
            while time.monotonic() < deadline:
                probe.spin_for(2.0)  # the page loads and renders meanwhile
                left = deadline - time.monotonic()
                png = page.screenshot(timeout=1e3 * max(left, 1.0))
                if _colour_pixels(png, blue) > 400:
                    break
            screenshot.write_bytes(png)
            # The live view keeps up: once the viewer has ingested the history the server gives
            # a page opened late, its latency badge is gone or under a second.
            badges = [latency_badge(png)]
            catch_up = time.monotonic() + CATCH_UP
            while (badges[-1] or 0.0) >= 1.0 and time.monotonic() < catch_up:
                probe.spin_for(3.0)
                badges.append(latency_badge(page.screenshot(timeout=60_000)))
            if os.environ.get(SCREENSHOT_ENV):
                # For the README: let the series fill in before the picture is taken.
                probe.spin_for(10.0)
                page.screenshot(path=os.environ[SCREENSHOT_ENV], timeout=90_000)
        finally:
            browser.close()
    commander.kill()
    blocked = [u for u in requested if not loopback(u)]
    drawn = _colour_pixels(png, blue)
    assert drawn > 400, f'no estimated stack on the screen ({drawn} px); see {screenshot}'
    assert (badges[-1] or 0.0) < 1.0, (
        f'the viewer still shows {badges[-1]:.1f} s latency {CATCH_UP:.0f} s after drawing; read '
        f'in turn: {badges}')
    assert _distinct_from_background(png) > 0.05, f'a nearly blank page; see {screenshot}'
    # Nothing but the page's web font link reached for the internet, and it was refused.
    assert all('fonts.googleapis.com' in u or 'fonts.gstatic.com' in u for u in blocked), blocked


def _viz_value(diagnostics, key: str) -> str | None:
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name == status_name('viz', ROBOT.label(STACK_SUBJECT)):
                return status_values(status).get(key)
    return None


@pytest.mark.graph
@pytest.mark.skipif(foxglove.client_missing() is not None, reason=str(foxglove.client_missing()))
def test_a_foxglove_client_decodes_the_live_markers_and_curvatures(graph):
    # Foxglove's own client packages (npm), not ours: they decode what the server sends from the
    # ros2msg schema it advertises, as Foxglove's panels do.
    config = REPO / 'skin_bringup' / 'config' / 'default.yaml'
    _, viz = start_stack(graph, config, ('seg0',), rate=10.0, foxglove=True, foxglove_port=0)
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)
    curvatures = probe.collect(Vector3Stamped, SEG.curvature, 1000)
    assert probe.spin_until(lambda: bool(_viz_value(diagnostics, 'foxglove_url')), 30.0), (
        f'viz did not report its Foxglove server:\n{viz.stderr()}')
    url = _viz_value(diagnostics, 'foxglove_url')
    assert url.startswith('ws://127.0.0.1:'), url
    # Before any client the server takes no stream: it costs nothing per message.
    geometry = probe.collect(SegmentGeometry, SEG.geometry, latched_qos())
    assert probe.spin_until(lambda: bool(geometry), 30.0), 'no geometry measured'
    before = len(diagnostics)
    assert probe.spin_until(lambda: len(diagnostics) > before + 1, 10.0)
    assert _viz_value(diagnostics, 'foxglove_subscribed') == ''
    commander = graph.start_python('commander', '-c', COMMANDER, '0', str(20.0 * PSI), '0', '0')
    commander.wait_for_output('commanding')
    # Bent by actuator 2 before the client connects, so what it decodes is not all zeros.
    assert probe.spin_until(lambda: bool(curvatures) and abs(curvatures[-1].vector.x) > 1.0,
                            15.0), 'the segment did not bend'

    client = foxglove.start_client(url, 60.0, {ROBOT.markers: 10, SEG.curvature: 100})
    try:
        assert probe.spin_until(lambda: client.poll() is not None, 90.0), 'client still running'
    finally:
        code, report, err = foxglove.report(client, stop=True)
    assert code == 0, f'client exited {code}: {report}\n{err}'
    # Every stream of the robot is offered, each with its ros2msg schema.
    assert {ROBOT.markers, SEG.curvature, SEG.curvature_reference, SEG.pressure_measured,
            SEG.tip_pose} <= set(report['advertised'])
    markers = report['topics'][ROBOT.markers]
    assert markers['schema'] == 'visualization_msgs/msg/MarkerArray'
    assert markers['received'] >= 10
    tubes = [m for m in markers['last']['markers'] if m['ns'] == 'estimated']
    assert tubes and all(m['header']['frame_id'] == ROBOT.base_frame for m in tubes)
    assert len(tubes[0]['points']) == 16
    decoded = report['topics'][SEG.curvature]
    assert decoded['schema'] == 'geometry_msgs/msg/Vector3Stamped'
    assert decoded['received'] >= 100
    # What the client decoded is what the estimator published, to the bit: the same stamp and
    # curvature as the probe received (bent by actuator 2, so not zero).
    last = decoded['last']
    stamp = (last['header']['stamp']['sec'], last['header']['stamp']['nanosec'])
    assert probe.spin_until(lambda: any(_key(m.header.stamp) == stamp for m in curvatures), 5.0)
    same = next(m for m in curvatures if _key(m.header.stamp) == stamp)
    assert (last['vector']['x'], last['vector']['y']) == (same.vector.x, same.vector.y)
    assert abs(same.vector.x) > 1.0
    # The client gone, the server lets go of the streams it took for it.
    before = len(diagnostics)
    assert probe.spin_until(
        lambda: len(diagnostics) > before and _viz_value(diagnostics, 'foxglove_subscribed') == '',
        10.0), f'still subscribed: {_viz_value(diagnostics, "foxglove_subscribed")}'
