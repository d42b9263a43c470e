#!/usr/bin/python3
"""An independent client stack against the real gsh-server: Python grpcio with stubs protoc
generated from the repository's gsh.proto and from grpc's own health and reflection protos.

Starts gsh-server on a free loopback port, then checks ClassifyCloud and ComputeDescriptor on a
synthetic cloud, GetModelInfo, grpc.health.v1 Check, server reflection, malformed requests
(INVALID_ARGUMENT with a message that names the problem), and a graceful SIGTERM (exit 0).
Any mismatch fails the run (non-zero exit).

usage: python_client_test.py --server BIN --model FILE --stubs DIR
"""

import argparse
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest

ARGS = None
SERVER = None
ADDRESS = None
HANG_GUARD_S = 600  # only a hang guard: ASan builds on a loaded machine start slowly


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sphere_xyz(points, radius=1.0):
    """x y z triples on a sphere (golden-angle spiral): deterministic, no numpy."""
    xyz = []
    for i in range(points):
        z = 1.0 - 2.0 * (i + 0.5) / points
        r = math.sqrt(1.0 - z * z)
        phi = 2.399963229728653 * i
        xyz += [radius * r * math.cos(phi), radius * r * math.sin(phi), radius * z]
    return xyz


def box_xyz(points_per_face, size=(2.0, 1.0, 0.5)):
    """x y z triples on the six faces of a box, on a regular grid."""
    n = max(2, int(math.sqrt(points_per_face)))
    xyz = []
    for axis in range(3):
        u_axis, v_axis = [a for a in range(3) if a != axis]
        for side in (-0.5, 0.5):
            for i in range(n):
                for j in range(n):
                    p = [0.0, 0.0, 0.0]
                    p[axis] = side * size[axis]
                    p[u_axis] = (i / (n - 1) - 0.5) * size[u_axis]
                    p[v_axis] = (j / (n - 1) - 0.5) * size[v_axis]
                    xyz += p
    return xyz


def start_server():
    global SERVER, ADDRESS
    ADDRESS = "127.0.0.1:%d" % free_port()
    log = tempfile.NamedTemporaryFile(prefix="gsh-python-e2e-", suffix=".log", delete=False)
    SERVER = subprocess.Popen(
        [ARGS.server, "--model", ARGS.model, "--address", ADDRESS, "--metrics-address", "",
         "--workers", "2", "--max-points", "5000", "--log-level", "warn"],
        stdout=log, stderr=subprocess.STDOUT)
    SERVER.log_path = log.name
    channel = grpc.insecure_channel(ADDRESS)
    health = health_pb2_grpc.HealthStub(channel)
    end = time.monotonic() + HANG_GUARD_S
    last = None
    while time.monotonic() < end:
        if SERVER.poll() is not None:
            raise RuntimeError("gsh-server exited during start-up:\n" + open(log.name).read())
        try:
            if health.Check(health_pb2.HealthCheckRequest(), timeout=2).status == \
                    health_pb2.HealthCheckResponse.SERVING:
                channel.close()
                return
        except grpc.RpcError as e:
            last = e.code()
        time.sleep(0.1)
    raise RuntimeError("gsh-server not SERVING after %d s (%s)" % (HANG_GUARD_S, last))


def stop_server():
    if SERVER is not None and SERVER.poll() is None:
        SERVER.kill()
        SERVER.wait()
    if SERVER is not None:
        os.unlink(SERVER.log_path)


class ClassifierTest(unittest.TestCase):
    def setUp(self):
        self.channel = grpc.insecure_channel(ADDRESS)
        self.stub = gsh_pb2_grpc.ClassifierStub(self.channel)

    def tearDown(self):
        self.channel.close()

    def info(self):
        return self.stub.GetModelInfo(gsh_pb2.GetModelInfoRequest(), timeout=60)

    def assert_invalid(self, call, request, *parts):
        with self.assertRaises(grpc.RpcError) as caught:
            call(request, timeout=120)
        error = caught.exception
        self.assertEqual(error.code(), grpc.StatusCode.INVALID_ARGUMENT, error.details())
        for part in parts:
            self.assertIn(part, error.details())

    def test_model_info(self):
        info = self.info()
        self.assertTrue(info.model_id)
        self.assertGreaterEqual(len(info.classes), 2)
        self.assertEqual(len(set(info.classes)), len(info.classes))
        self.assertEqual(info.limits.max_points, 5000)
        self.assertEqual(info.limits.workers, 2)
        self.assertIn("num_types", info.parameters)

    def test_classify_synthetic_shapes(self):
        classes = list(self.info().classes)
        for name, xyz in (("sphere", sphere_xyz(1500)), ("box", box_xyz(300))):
            with self.subTest(shape=name):
                request = gsh_pb2.ClassifyCloudRequest(cloud=gsh_pb2.Cloud(xyz=xyz), top_k=0, client_tag=name)
                response = self.stub.ClassifyCloud(request, timeout=120)
                self.assertEqual(response.client_tag, name)
                self.assertEqual(len(response.labels), len(classes))  # top_k 0: every class
                self.assertEqual(sorted(l.label for l in response.labels), sorted(classes))
                scores = [l.score for l in response.labels]
                self.assertEqual(scores, sorted(scores, reverse=True))
                self.assertAlmostEqual(sum(scores), 1.0, delta=1e-3)
                self.assertTrue(all(0.0 <= s <= 1.0 for s in scores))
                self.assertEqual(response.diagnostics.points_received, len(xyz) // 3)
                self.assertGreater(response.diagnostics.points_used, 0)
                self.assertGreater(response.diagnostics.total_milliseconds, 0.0)
                self.assertTrue(response.model_id)

    def test_same_cloud_same_answer(self):
        request = gsh_pb2.ClassifyCloudRequest(cloud=gsh_pb2.Cloud(xyz=sphere_xyz(800)), top_k=3)
        first = self.stub.ClassifyCloud(request, timeout=120)
        second = self.stub.ClassifyCloud(request, timeout=120)
        self.assertEqual([(l.label, l.score) for l in first.labels], [(l.label, l.score) for l in second.labels])

    def test_compute_descriptor(self):
        info = self.info()
        cloud = gsh_pb2.Cloud(xyz=sphere_xyz(1500))
        # Unspecified: the model's own descriptor.
        response = self.stub.ComputeDescriptor(gsh_pb2.ComputeDescriptorRequest(cloud=cloud), timeout=120)
        self.assertEqual(response.kind, info.descriptor_kind)
        self.assertEqual(len(response.values), response.rows * response.cols)
        self.assertTrue(all(v >= 0.0 for v in response.values))
        if response.kind == gsh_pb2.DESCRIPTOR_KIND_GSH:
            num_types = int(info.parameters["num_types"])
            self.assertEqual(response.rows, num_types * (num_types + 1) // 2)  # the paper's type pairs
            self.assertEqual(len(response.point_types), response.diagnostics.points_used)
        # ESF needs no codebook, so every model computes it: one row of 10 x 64 bins summing to 1.
        esf = self.stub.ComputeDescriptor(
            gsh_pb2.ComputeDescriptorRequest(cloud=cloud, kind=gsh_pb2.DESCRIPTOR_KIND_ESF), timeout=120)
        self.assertEqual((esf.kind, esf.rows, esf.cols), (gsh_pb2.DESCRIPTOR_KIND_ESF, 1, 640))
        self.assertAlmostEqual(sum(esf.values), 1.0, delta=1e-3)

    def test_support_plane_drops_the_table(self):
        # The sphere resting above z = -1.01 with a ring of table around it, seen from above; the
        # table's plane sent with the cloud takes the ring, so the descriptor is the sphere's alone.
        sphere = sphere_xyz(1200)
        ring = []
        for i in range(400):
            r, phi = 1.2 + 0.001 * i, 0.0157 * i
            ring += [r * math.cos(phi), r * math.sin(phi), -1.01]
        def esf(xyz, plane):
            cloud = gsh_pb2.Cloud(xyz=xyz, viewpoint=[0.0, 0.0, 5.0], support_plane=plane)
            request = gsh_pb2.ComputeDescriptorRequest(cloud=cloud, kind=gsh_pb2.DESCRIPTOR_KIND_ESF)
            return list(self.stub.ComputeDescriptor(request, timeout=120).values)
        alone = esf(sphere, [])
        self.assertEqual(esf(sphere + ring, [0.0, 0.0, 1.0, 1.01, 0.005]), alone)
        self.assertNotEqual(esf(sphere + ring, []), alone)

    def test_stream_in_order(self):
        requests = [gsh_pb2.ClassifyCloudRequest(cloud=gsh_pb2.Cloud(xyz=sphere_xyz(300 + 100 * i)),
                                                 top_k=1, client_tag="t%d" % i) for i in range(4)]
        tags = [r.client_tag for r in self.stub.ClassifyStream(iter(requests), timeout=300)]
        self.assertEqual(tags, ["t0", "t1", "t2", "t3"])

    def test_malformed_requests(self):
        good = sphere_xyz(1000)
        cases = [
            ("empty", gsh_pb2.Cloud(), ["empty"]),
            ("xyz not a multiple of 3", gsh_pb2.Cloud(xyz=good + [1.0]), ["multiple of 3"]),
            ("NaN", gsh_pb2.Cloud(xyz=good[:4] + [float("nan")] + good[5:]), ["xyz[4]", "not finite"]),
            ("Inf", gsh_pb2.Cloud(xyz=[float("inf")] + good[1:]), ["xyz[0]", "not finite"]),
            ("normals mismatch", gsh_pb2.Cloud(xyz=good, normals=[0.0, 0.0, 1.0] * 10), ["normals", "30"]),
            ("too many points", gsh_pb2.Cloud(xyz=sphere_xyz(5001)), ["5001", "5000"]),
            ("support plane of 4 values", gsh_pb2.Cloud(xyz=good, support_plane=[0.0, 0.0, 1.0, 0.0]),
             ["support_plane has 4 values"]),
            ("support plane through the sensor", gsh_pb2.Cloud(xyz=good, support_plane=[0.0, 0.0, 1.0, 0.0, 0.01]),
             ["sensor lies within the distance"]),
        ]
        for name, cloud, parts in cases:
            with self.subTest(case=name):
                self.assert_invalid(self.stub.ClassifyCloud, gsh_pb2.ClassifyCloudRequest(cloud=cloud), *parts)
                self.assert_invalid(self.stub.ComputeDescriptor,
                                    gsh_pb2.ComputeDescriptorRequest(cloud=cloud, kind=gsh_pb2.DESCRIPTOR_KIND_ESF),
                                    *parts)
        with self.subTest(case="unknown kind"):
            self.assert_invalid(self.stub.ComputeDescriptor,
                                gsh_pb2.ComputeDescriptorRequest(cloud=gsh_pb2.Cloud(xyz=good), kind=42), "42")
        with self.subTest(case="top_k above the class count"):
            self.assert_invalid(self.stub.ClassifyCloud,
                                gsh_pb2.ClassifyCloudRequest(cloud=gsh_pb2.Cloud(xyz=good), top_k=1000), "top_k")


class HealthTest(unittest.TestCase):
    def test_serving(self):
        with grpc.insecure_channel(ADDRESS) as channel:
            health = health_pb2_grpc.HealthStub(channel)
            for service in ("", "gsh.v1.Classifier"):
                with self.subTest(service=service):
                    response = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=30)
                    self.assertEqual(response.status, health_pb2.HealthCheckResponse.SERVING)
            with self.assertRaises(grpc.RpcError) as caught:
                health.Check(health_pb2.HealthCheckRequest(service="no.such.Service"), timeout=30)
            self.assertEqual(caught.exception.code(), grpc.StatusCode.NOT_FOUND)


class ReflectionTest(unittest.TestCase):
    def reflect(self, **request):
        with grpc.insecure_channel(ADDRESS) as channel:
            stub = reflection_pb2_grpc.ServerReflectionStub(channel)
            responses = list(stub.ServerReflectionInfo(iter([reflection_pb2.ServerReflectionRequest(**request)]),
                                                       timeout=30))
        self.assertEqual(len(responses), 1)
        return responses[0]

    def test_lists_services(self):
        names = [s.name for s in self.reflect(list_services="").list_services_response.service]
        self.assertIn("gsh.v1.Classifier", names)
        self.assertIn("grpc.health.v1.Health", names)

    def test_describes_the_classifier(self):
        response = self.reflect(file_containing_symbol="gsh.v1.Classifier")
        files = [descriptor_pb2.FileDescriptorProto.FromString(b)
                 for b in response.file_descriptor_response.file_descriptor_proto]
        gsh_file = [f for f in files if f.package == "gsh.v1"]
        self.assertTrue(gsh_file, [f.name for f in files])
        methods = {m.name for s in gsh_file[0].service for m in s.method}
        self.assertEqual(methods, {"ClassifyCloud", "ClassifyStream", "ComputeDescriptor", "GetModelInfo"})

    def test_describes_every_listed_service(self):
        # grpcurl and buf call a method through reflection alone: every service the server lists
        # must come with its descriptor (the health service's did not: gRPC's default health
        # service has no protobuf descriptor of its own).
        for name in [s.name for s in self.reflect(list_services="").list_services_response.service]:
            response = self.reflect(file_containing_symbol=name)
            self.assertFalse(response.HasField("error_response"),
                             f"{name}: {response.error_response.error_message}")
            files = [descriptor_pb2.FileDescriptorProto.FromString(b)
                     for b in response.file_descriptor_response.file_descriptor_proto]
            package, _, service = name.rpartition(".")
            found = [s for f in files if f.package == package for s in f.service if s.name == service]
            self.assertTrue(found, f"{name}: not in {[f.name for f in files]}")
        health = self.reflect(file_containing_symbol="grpc.health.v1.Health")
        files = [descriptor_pb2.FileDescriptorProto.FromString(b)
                 for b in health.file_descriptor_response.file_descriptor_proto]
        methods = {m.name for f in files for s in f.service if s.name == "Health" for m in s.method}
        self.assertEqual(methods, {"Check", "Watch"})


class ShutdownTest(unittest.TestCase):
    # Stops the shared server, so main() runs it last.
    def test_sigterm_exits_zero_and_stops_serving(self):
        SERVER.send_signal(signal.SIGTERM)
        self.assertEqual(SERVER.wait(timeout=HANG_GUARD_S), 0, open(SERVER.log_path).read())
        with grpc.insecure_channel(ADDRESS) as channel:
            with self.assertRaises(grpc.RpcError) as caught:
                health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(), timeout=10)
            self.assertEqual(caught.exception.code(), grpc.StatusCode.UNAVAILABLE)


def main():
    global ARGS, grpc, descriptor_pb2, gsh_pb2, gsh_pb2_grpc, health_pb2, health_pb2_grpc
    global reflection_pb2, reflection_pb2_grpc
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", required=True)
    parser.add_argument("--model", required=True)
    parser.add_argument("--stubs", required=True, help="folder of the protoc-generated Python modules")
    ARGS, rest = parser.parse_known_args()
    sys.path.insert(0, ARGS.stubs)
    import grpc
    from google.protobuf import descriptor_pb2
    from gsh.v1 import gsh_pb2, gsh_pb2_grpc
    import health_pb2, health_pb2_grpc
    import reflection_pb2, reflection_pb2_grpc

    loader = unittest.TestLoader()
    suite = unittest.TestSuite()
    for case in (ClassifierTest, HealthTest, ReflectionTest, ShutdownTest):  # shutdown last
        suite.addTests(loader.loadTestsFromTestCase(case))
    start_server()
    try:
        result = unittest.TextTestRunner(verbosity=2).run(suite)
    finally:
        stop_server()
    return 0 if result.wasSuccessful() and result.testsRun > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
