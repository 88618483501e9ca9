"""Recording to MCAP, reading back with rosbags and the mcap reader, replay, report."""

import asyncio
import io
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from foxglove_client import bag_series
from foxglove_client import collect
from foxglove_client import connect
from foxglove_client import free_port
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores
from rosbags.typesys import get_typestore

from quad_sim.core import frames
from quad_sim.ros import bag
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.foxglove_view import TOPICS
from ros_harness import Processes
from ros_harness import Watcher
from ros_harness import new_domain

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ('sim_node', 'path_node', 'lidar_node', 'policy_node', 'recorder_node',
               'viewer_node', 'replay', 'report', 'reindex', 'twin')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One short lockstep episode among obstacles, recorded, split every 0.5 s of sim time
    (so that every reader here reads a bag of several files)."""
    tmp = tmp_path_factory.mktemp('rec')
    config = tmp / 'sim.yaml'
    config.write_text('episode: {max_steps: 200}\n')
    procs = Processes(new_domain())
    try:
        twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario',
                            '3d-obstacles', '--seed', '2', '--controller', 'baseline',
                            '--config', str(config),
                            '--record', str(tmp / 'bag'), '--record-split', '0.5',
                            '--timeout', '150'])
        out, _ = twin.communicate(timeout=180)
        assert twin.returncode == 0, out
    finally:
        procs.stop_all()
    return tmp / 'bag'


@pytest.mark.expensive
def test_bag_has_rosbag2_metadata_v9(recorded):
    info = yaml.safe_load((recorded / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [f'bag_{k}.mcap' for k in range(len(info['files']))]
    assert len(info['files']) >= 4  # 2 s of sim time
    assert [f.name for f in bag.mcap_files(recorded)] == info['relative_file_paths']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) >= {'/odom', '/scan', '/cmd/action', '/path', '/obstacles',
                           '/episode/status', '/clock', '/start_pose'}
    odom = topics['/odom']
    assert odom['topic_metadata']['type'] == 'nav_msgs/msg/Odometry'
    assert odom['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert odom['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    path_qos = topics['/path']['topic_metadata']['offered_qos_profiles'][0]
    assert path_qos['durability'] == 'transient_local'
    assert odom['message_count'] >= 201  # every state of the 200 steps, plus re-sends
    assert info['message_count'] == sum(t['message_count'] for t in topics.values())
    # Log time is the recorder's sim clock, which trails the last messages by a few steps.
    assert info['duration']['nanoseconds'] > 1_500_000_000  # of the 2 s of sim time


def test_mcap_follows_the_ros2_profile(recorded):
    with open(recorded / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    schemas = {s.name: s for s in summary.schemas.values()}
    odom = schemas['nav_msgs/msg/Odometry']
    assert odom.encoding == 'ros2msg'
    text = odom.data.decode()
    assert 'MSG: geometry_msgs/PoseWithCovariance' in text and 'MSG: std_msgs/Header' in text
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert 'offered_qos_profiles' in channel.metadata
    assert summary.statistics.message_count == sum(summary.statistics.channel_message_counts
                                                   .values())
    assert summary.chunk_indexes  # chunked, so a killed recording keeps its chunks


def test_rosbags_reads_the_same_states_as_rclpy(recorded):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(recorded) as reader:
        odom = [typestore.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()
                if c.topic == '/odom']
    ours = [r.message() for r in bag.read(recorded, {'/odom'}).records]
    assert len(odom) == len(ours) > 200
    a = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odom])
    b = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in ours])
    assert np.array_equal(a, b)


def test_bag_has_the_transforms_at_every_odometry_stamp_for_every_reader(recorded):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(recorded) as reader:
        decoded = {t: [typestore.deserialize_cdr(raw, c.msgtype)
                       for c, _, raw in reader.messages() if c.topic == t]
                   for t in ('/tf', '/tf_static', '/ground_truth')}
    seeking = []
    for file in bag.mcap_files(recorded):
        with open(file, 'rb') as f:
            seeking += [typestore.deserialize_cdr(m.data, s.name) for s, _, m in
                        make_reader(f).iter_messages(topics=['/tf'])]
    assert len(seeking) == len(decoded['/tf']) > 200
    (mount,) = decoded['/tf_static']
    assert [(t.header.frame_id, t.child_frame_id) for t in mount.transforms] == [
        ('base_link', 'lidar_link')]
    transforms = {}
    for msg in seeking:
        (to_odom, to_body) = msg.transforms
        assert (to_odom.header.frame_id, to_odom.child_frame_id, to_body.header.frame_id,
                to_body.child_frame_id) == ('map', 'odom', 'odom', 'base_link')
        stamp = to_odom.header.stamp
        transforms[(stamp.sec, stamp.nanosec)] = (to_odom.transform, to_body.transform)
    for state in decoded['/ground_truth']:
        stamp = state.header.stamp
        to_odom, to_body = transforms[(stamp.sec, stamp.nanosec)]
        q1 = np.array([to_odom.rotation.w, to_odom.rotation.x, to_odom.rotation.y,
                       to_odom.rotation.z])
        t2 = to_body.translation
        p = np.array([to_odom.translation.x, to_odom.translation.y, to_odom.translation.z])
        p += frames.quat_to_matrix(q1) @ np.array([t2.x, t2.y, t2.z])
        truth = state.pose.pose.position
        assert np.allclose(p, [truth.x, truth.y, truth.z], atol=1e-9)
    # rosbag2's index of the bag knows the type and its hash.
    info = yaml.safe_load((recorded / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    tf = {t['topic_metadata']['name']: t['topic_metadata']
          for t in info['topics_with_message_count']}['/tf']
    assert tf['type'] == 'tf2_msgs/msg/TFMessage'
    # Jazzy's own hash of the type (as rosbag2 records it elsewhere).
    assert tf['type_description_hash'] == (
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087')


def test_report_from_the_bag_alone(recorded, tmp_path):
    from quad_sim.ros.report import main

    assert main([str(recorded), '--out', str(tmp_path)]) == 0
    import json

    summary = json.loads((tmp_path / 'report.json').read_text())
    assert summary['episodes'] == 1
    assert summary['mean_episode_time_s'] == pytest.approx(2.0)
    assert 0.0 <= summary['mean_progress'] <= 1.0
    for name in ('trajectory.png', 'ape.png'):
        assert (tmp_path / name).stat().st_size > 10_000
    assert '| failure_rate |' in (tmp_path / 'report.md').read_text()


def test_replay_republishes_what_was_recorded(recorded):
    domain = new_domain()
    procs, watcher = Processes(domain), Watcher(domain)
    try:
        received = []
        watcher.node.create_subscription(conv.Odometry, topics.ODOM, received.append,
                                         topics.DEEP, raw=True)
        expected = [r.data for r in bag.read(recorded, {'/odom'}).records]
        replay = procs.start([sys.executable, '-m', 'quad_sim.ros.replay', str(recorded),
                              '--rate', '5', '--topics', '/odom', '/path',
                              '--wait-for-subscribers', '1'])
        watcher.spin_until(lambda: len(received) >= len(expected) or replay.poll() is not None,
                           90, 'replayed odometry')
        assert replay.wait(60) == 0, replay.stdout.read()
        watcher.spin_until(lambda: len(received) >= len(expected), 30, 'the last messages')
        assert received == expected  # the recorded bytes, in order
    finally:
        procs.stop_all()
        watcher.close()


def test_replay_plays_a_bag_into_the_live_view(recorded):
    procs = Processes(new_domain())
    port = free_port()
    try:
        replay = procs.start([sys.executable, '-m', 'quad_sim.ros.replay', str(recorded),
                              '--loop', '--foxglove', str(port)])

        async def watch():
            ws = await connect(port, 60)
            try:
                return await collect(ws, lambda m: all(m.get(t) for t in TOPICS), 90)
            finally:
                await ws.close()

        messages = asyncio.run(watch())
        assert replay.poll() is None  # still looping
    finally:
        procs.stop_all()
    assert all(messages.get(t) for t in TOPICS), {t: len(m) for t, m in messages.items()}
    spheres = bag.read(recorded, {'/obstacles'}).records[-1].message()
    entities = {e.id: e for _, update in messages['/scene'] for e in update.entities}
    assert len(entities['obstacles'].spheres) == len(
        [m for m in spheres.markers if m.action == m.ADD])


def test_the_layouts_bag_series_read_what_the_bag_carries(recorded):
    # Opened as a file, a bag has no /metrics: the layout plots the sim's status by key.
    layout = json.loads((ROOT / 'docs/foxglove/twin_layout.json').read_text())
    keys = bag_series(layout)
    statuses = [conv.status_values(r.message())
                for r in bag.read(recorded, {'/' + topics.STATUS}).records]
    flown = [values for values in statuses if values['step'] != '0']  # step 0: no reward yet
    assert keys and len(flown) > 100
    for values in flown:
        assert all(np.isfinite(float(values[k])) for k in keys), values


def _every_reader_count(folder: Path) -> dict[str, int]:
    """Messages each reader finds: the project's, the mcap seeking reader's (file by file),
    rosbags' and metadata.yaml's (rosbag2's index of the bag)."""
    seeking = 0
    for file in bag.mcap_files(folder):
        with open(file, 'rb') as f:
            seeking += sum(1 for _ in make_reader(f).iter_messages())
    with RosbagsReader(folder) as reader:
        rosbags = sum(1 for _ in reader.messages())
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {'ours': len(bag.read(folder).records), 'seeking': seeking, 'rosbags': rosbags,
            'metadata': info['message_count']}


def _split_bag(folder: Path) -> list[bag.Record]:
    """A bag of 3.5 s of odometry at 100 Hz and one status at its start, split every second
    of log time into four files; the records written."""
    writer = bag.BagWriter(folder, max_duration_ns=1_000_000_000)
    writer.add_topic(topics.STATUS, 'diagnostic_msgs/msg/DiagnosticStatus', [topics.LATCHED])
    writer.add_topic(topics.ODOM, 'nav_msgs/msg/Odometry', [topics.STREAM])
    status = serialize_message(conv.DiagnosticStatus(name='episode'))
    writer.write(topics.STATUS, status, 0)
    written = [bag.Record(topics.STATUS, 'diagnostic_msgs/msg/DiagnosticStatus', 0, status)]
    x = np.zeros(13)
    x[3] = 1.0
    for k in range(350):
        x[0] = 0.01 * k
        data = wire.odometry(x, (0, 10_000_000 * k))
        writer.write(topics.ODOM, data, 10_000_000 * k)
        written.append(bag.Record(topics.ODOM, 'nav_msgs/msg/Odometry', 10_000_000 * k, data))
    writer.close()
    return written


def test_a_split_bag_opens_file_by_file_and_whole_in_every_reader(tmp_path):
    folder = tmp_path / 'split'
    written = _split_bag(folder)
    files = bag.mcap_files(folder)
    assert [f.name for f in files] == [f'split_{k}.mcap' for k in range(4)]
    # Each file opens on its own in the seeking reader: its own schemas, channels, summary,
    # and sequence numbers from 0.
    for k, file in enumerate(files):
        with open(file, 'rb') as f:
            messages = list(make_reader(f).iter_messages())
        odom = [m for _, c, m in messages if c.topic == topics.ODOM]
        assert [m.log_time for m in odom] == [10_000_000 * i for i in
                                              range(100 * k, min(100 * k + 100, 350))]
        assert [m.sequence for m in odom] == list(range(len(odom)))
        assert len(messages) == len(odom) + (k == 0)  # the status in the first file only
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == [f.name for f in files]
    assert [f['message_count'] for f in info['files']] == [101, 100, 100, 50]
    assert [f['starting_time']['nanoseconds_since_epoch'] for f in info['files']] == [
        0, 1_000_000_000, 2_000_000_000, 3_000_000_000]
    assert [f['duration']['nanoseconds'] for f in info['files']] == [990_000_000] * 3 + [
        490_000_000]
    assert info['message_count'] == 351 and info['duration']['nanoseconds'] == 3_490_000_000
    contents = bag.read(folder)
    assert contents.complete and contents.records == written
    with RosbagsReader(folder) as reader:
        assert [(c.topic, t, raw) for c, t, raw in reader.messages()] == [
            (r.topic, r.log_time_ns, r.data) for r in written]
    # A complete bag is left as it is.
    before = {f: f.read_bytes() for f in folder.iterdir()}
    assert bag.reindex(folder)[1] == []
    assert {f: f.read_bytes() for f in folder.iterdir()} == before


def test_a_split_bag_cut_short_loses_only_its_last_files_open_chunk(tmp_path):
    folder = tmp_path / 'split'
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bag, 'CHUNK_SIZE', 4096)
        written = _split_bag(folder)
    last = bag.mcap_files(folder)[-1]
    with open(last, 'rb') as f:
        (footer,) = [r for r in StreamReader(f).records if isinstance(r, Footer)]
    last.write_bytes(last.read_bytes()[: footer.summary_start * 3 // 4])  # amid its chunks
    contents = bag.read(folder)
    assert not contents.complete
    kept = len(contents.records)
    assert 301 < kept < 351 and contents.records == written[:kept]
    assert bag.reindex(folder)[1] == [last.with_name(last.name + '.cut')]
    counts = _every_reader_count(folder)
    assert set(counts.values()) == {kept}, counts
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert [f['message_count'] for f in info['files']] == [101, 100, 100, kept - 301]


@pytest.mark.parametrize('begun', ['nothing', 'its header'])
def test_a_split_bag_cut_as_its_next_file_began_loses_nothing(tmp_path, begun):
    folder = tmp_path / 'split'
    written = _split_bag(folder)
    data = b''
    if begun == 'its header':  # what a recorder killed right after a split leaves
        stream = io.BytesIO()
        Writer(stream).start(profile='ros2', library=bag.LIBRARY)
        data = stream.getvalue()
    (folder / 'split_4.mcap').write_bytes(data)
    contents = bag.read(folder)
    assert not contents.complete and contents.records == written
    assert bag.reindex(folder)[1] == [folder / 'split_4.mcap.cut']
    assert (folder / 'split_4.mcap.cut').read_bytes() == data
    assert set(_every_reader_count(folder).values()) == {351}
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(info['files']) == 4
    assert bag.read(folder).complete


def test_a_bag_splits_by_size_as_chunks_reach_the_disk(tmp_path):
    folder = tmp_path / 'sized'
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bag, 'CHUNK_SIZE', 4096)
        writer = bag.BagWriter(folder, max_size=20_000)
        writer.add_topic(topics.ODOM, 'nav_msgs/msg/Odometry', [topics.STREAM])
        rng = np.random.default_rng(0)
        for k in range(2000):  # random states: chunks that compress little
            writer.write(topics.ODOM, wire.odometry(rng.normal(size=13), (0, k)), k)
        writer.close()
    sizes = [f.stat().st_size for f in bag.mcap_files(folder)]
    assert len(sizes) > 3
    # Each file but the last closed at the first chunk past the size, plus its summary.
    assert all(20_000 <= s < 20_000 + 2 * 4096 for s in sizes[:-1]), sizes
    assert len(bag.read(folder).records) == 2000


@pytest.mark.expensive
def test_a_recorder_killed_anywhere_leaves_a_bag_that_reindex_opens_to_every_reader(
        tmp_path):
    rng = np.random.default_rng(0)
    domain = new_domain()
    procs, watcher = Processes(domain), Watcher(domain)
    try:
        pub = watcher.node.create_publisher(conv.Odometry, topics.ODOM, topics.STREAM)
        x = np.zeros(13)
        x[3] = 1.0
        sent = itertools.count()
        split_into = []
        for kill in range(6):  # killed at a random size: from inside the first chunk to a few
            folder = tmp_path / f'killed{kill}'
            split = ['max_bag_size:=40000'] if kill % 2 else []  # and a bag split in files
            rec = procs.node('recorder_node', f'output:={folder}', 'topics:=[odom]', *split)
            watcher.spin_until(lambda: pub.get_subscription_count() > 0, 60, 'the recorder')
            size = int(rng.uniform(2_000, 200_000))

            def grown(folder=folder, size=size) -> bool:
                # A depth-10 queue drops messages under a burst: publish until the files show
                # the size.
                for k in itertools.islice(sent, 100):
                    pub.publish(conv.state_to_odometry(x, conv.to_time(k * 0.01)))
                return sum(f.stat().st_size for f in folder.glob('*.mcap')) > size

            watcher.spin_until(grown, 120, f'{size} bytes on disk')
            os.killpg(rec.pid, 9)
            rec.wait(10)
            watcher.spin_until(lambda: pub.get_subscription_count() == 0, 60, 'the kill')
            cut = bag.read(folder)
            assert not cut.complete
            stamps = [conv.from_time(r.message().header.stamp) for r in cut.records]
            assert stamps == sorted(stamps)
            files = bag.mcap_files(folder)
            split_into.append(len(files) if split else 0)
            with open(files[-1], 'rb') as f:  # the stock seeking reader finds nothing before
                with pytest.raises(Exception):  # noqa: B017 (it raises many types)
                    list(make_reader(f).iter_messages())
            run = subprocess.run([sys.executable, '-m', 'quad_sim.ros.reindex', str(folder)],
                                 capture_output=True, text=True, timeout=120)
            assert run.returncode == 0, run.stderr
            assert (folder / f'{files[-1].name}.cut').is_file()
            counts = _every_reader_count(folder)
            assert set(counts.values()) == {len(cut.records)}, counts
            assert bag.read(folder).complete
            # Reindexing a complete bag leaves it as it is.
            before = {f: f.read_bytes() for f in folder.iterdir()}
            assert subprocess.run([sys.executable, '-m', 'quad_sim.ros.reindex', str(folder)],
                                  capture_output=True, timeout=120).returncode == 0
            assert {f: f.read_bytes() for f in folder.iterdir()} == before
        assert max(split_into) > 1, split_into
    finally:
        procs.stop_all()
        watcher.close()


@pytest.mark.expensive
def test_report_and_replay_read_a_twin_recording_cut_off_mid_episode(tmp_path):
    from quad_sim.ros.report import main as report

    domain = new_domain()
    procs, watcher = Processes(domain), Watcher(domain)
    try:
        statuses = []
        watcher.node.create_subscription(conv.DiagnosticStatus, topics.STATUS,
                                         statuses.append, topics.DEEP)
        twin = procs.start([sys.executable, '-m', 'quad_sim.ros.twin', '--scenario', '3d',
                            '--controller', 'baseline', '--record', str(tmp_path / 'cut'),
                            '--timeout', '200'])
        watcher.spin_until(lambda: len(statuses) > 3000, 180, '3000 steps')
        # The recorder is the twin's child, in a process group of its own.
        out = subprocess.run(['pkill', '-9', '-f', f'output:={tmp_path / "cut"}'])
        assert out.returncode == 0
        twin.communicate(timeout=120)  # the twin stops: a node died
    finally:
        procs.stop_all()
        watcher.close()
    contents = bag.read(tmp_path / 'cut')
    assert not contents.complete and len(contents.records) > 1000
    assert report([str(tmp_path / 'cut'), '--out', str(tmp_path / 'report')]) == 0
    summary = yaml.safe_load((tmp_path / 'report' / 'report.json').read_text())
    assert summary == {'episodes': 0, 'episodes_cut': 1}  # cut, not scored as a failure
    run = subprocess.run([sys.executable, '-m', 'quad_sim.ros.replay', str(tmp_path / 'cut'),
                          '--rate', '50', '--topics', '/path', '/odom'],
                         capture_output=True, text=True, timeout=300,
                         env={**os.environ, 'ROS_DOMAIN_ID': str(new_domain()),
                              'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    assert run.returncode == 0, run.stderr
    assert 'was cut short' in run.stderr and 'replay: published' in run.stderr


def test_missing_and_corrupt_bags_are_clear_errors(tmp_path, capsys):
    from quad_sim.ros.report import main

    assert main([str(tmp_path / 'nope')]) == 2
    assert 'no bag' in capsys.readouterr().err
    (tmp_path / 'bad.mcap').write_bytes(b'\x89MCAP0\r\n garbage')
    assert main([str(tmp_path / 'bad.mcap')]) == 2
    assert 'cannot read bag' in capsys.readouterr().err
    (tmp_path / 'empty.mcap').write_bytes(b'')  # says why, not just that it cannot
    assert main([str(tmp_path / 'empty.mcap')]) == 2
    assert 'not an MCAP file (0 bytes and no MCAP header)' in capsys.readouterr().err


def test_install_has_the_layout_ros2_run_needs():
    prefix = Path(sys.prefix)
    assert (prefix / 'share/ament_index/resource_index/packages/quad_sim').is_file()
    assert (prefix / 'share/quad_sim/package.xml').is_file()
    for name in EXECUTABLES:
        exe = prefix / 'lib/quad_sim' / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    # What `ros2 run` does: find the prefix in the ament index, run lib/<pkg>/<exe>.
    from ament_index_python.packages import get_package_prefix

    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    found = Path(get_package_prefix('quad_sim'))
    run = subprocess.run([str(found / 'lib/quad_sim/sim_node'), '--ros-args', '-p',
                          'mode:=warp'], capture_output=True, text=True, timeout=60,
                         env={**os.environ, 'ROS_DOMAIN_ID': str(new_domain())})
    assert run.returncode == 2 and 'mode must be one of' in run.stderr + run.stdout
