import numpy as np

from drake_inspect.kalman import (
    blocks_to_vector,
    covariance_step,
    covariance_traces,
    is_diagonal,
    joseph_update,
    predict,
    simple_update,
    variance_step,
    vector_to_blocks,
)


def test_scalar_hand_computation():
    # P = 1, w = 1e-6, v = 1e-5: P- = 1.000001, K = P-/(P- + v), P+ = P- v / (P- + v).
    prior = predict(np.eye(3), 1e-6)
    np.testing.assert_allclose(prior, 1.000001 * np.eye(3))
    gain, posterior = joseph_update(prior, 1e-5)
    np.testing.assert_allclose(gain, 1.000001 / 1.000011 * np.eye(3), rtol=1e-14)
    np.testing.assert_allclose(posterior, 1.000001 * 1e-5 / 1.000011 * np.eye(3), rtol=1e-12)
    np.testing.assert_allclose(variance_step(1.0, 1e-6, 1e-5), 1.000001 * 1e-5 / 1.000011, rtol=1e-14)


def test_joseph_equals_simple_form_and_stays_spd():
    rng = np.random.default_rng(3)
    for _ in range(20):
        root = rng.standard_normal((5, 3, 3))
        P = root @ root.swapaxes(1, 2) + 1e-3 * np.eye(3)
        v = 10 ** rng.uniform(-8, 0)
        prior = predict(P, 1e-6)
        _, joseph = joseph_update(prior, v)
        np.testing.assert_allclose(joseph, simple_update(prior, v), rtol=1e-7, atol=1e-12 * np.abs(prior).max())
        np.testing.assert_array_equal(joseph, joseph.swapaxes(1, 2))
        assert np.linalg.eigvalsh(joseph).min() > 0


def test_isotropic_map_moves_eigenvalues_by_the_scalar_recursion():
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    eigenvalues = np.array([1.0, 1e-3, 1e-6])
    P = Q @ np.diag(eigenvalues) @ Q.T
    stepped = covariance_step(P, 1e-6, 3.5e-8)
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvalsh(stepped)), np.sort(variance_step(eigenvalues, 1e-6, 3.5e-8)), rtol=1e-9
    )


def test_vector_layout_round_trip():
    blocks = np.arange(2 * 9, dtype=float).reshape(2, 3, 3)
    vector = blocks_to_vector(blocks)
    np.testing.assert_array_equal(vector[9:12], [9, 10, 11])  # point 1, row 0
    np.testing.assert_array_equal(vector_to_blocks(vector), blocks)


def test_diagonal_blocks_take_the_entrywise_path_and_agree_with_the_matrix_form():
    # A rotation R makes the blocks full; F commutes with it (W, V isotropic), so
    # R^T F(R D R^T) R, computed by the matrix form, must equal F(D), computed entry by entry.
    rng = np.random.default_rng(5)
    R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    diagonal = np.stack([np.diag(rng.uniform(1e-8, 1.0, 3)) for _ in range(4)])
    rotated = R @ diagonal @ R.T
    assert is_diagonal(diagonal) and not is_diagonal(rotated)
    for v in (1e-8, 3.5e-8, 1e-3):
        stepped = covariance_step(diagonal, 1e-6, v)
        assert is_diagonal(stepped)
        np.testing.assert_allclose(R.T @ covariance_step(rotated, 1e-6, v) @ R, stepped, rtol=1e-9, atol=1e-18)
        gain, _ = joseph_update(predict(diagonal, 1e-6), v)
        rotated_gain, _ = joseph_update(predict(rotated, 1e-6), v)
        np.testing.assert_allclose(R.T @ rotated_gain @ R, gain, atol=1e-12)
    variances = np.array([1e-8, 3.5e-8, 1e-3, 2e-7])
    traces = covariance_traces(diagonal, 1e-6, variances)
    np.testing.assert_allclose(traces, covariance_traces(rotated, 1e-6, variances), rtol=1e-9)
    blocks = diagonal
    for k, v in enumerate(variances):
        blocks = covariance_step(blocks, 1e-6, v)
        np.testing.assert_allclose(traces[k + 1], np.trace(blocks, axis1=1, axis2=2).sum(), rtol=1e-14)
