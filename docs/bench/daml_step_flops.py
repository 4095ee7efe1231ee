"""FLOP count of one DAML meta-training step, as XLA counts it (docs/PERFORMANCE.md).

The step of ../../shared/reference/daml_ref_jax.py (the speed yardstick), written for two
shapes, compiled with jax.jit and measured with XLA's cost analysis, without running it:

  small  the reference's own computation (4 tasks x 20 frames, 3 conv layers of 16 filters
         on 64x64, 1 inner step, regression head): checks the count against the reference's
  paper the paper preset's DAML temporal pushing cell (`paper_repro bench meta-step --preset
         paper`): 10 tasks x 40 frames, 90x100 RGB, conv 3x3 64 filters with strides
         2, 2, 2, 1, 1, layer norm (affine) + ReLU, spatial soft-argmax (f: 128),
         [f, state 9, bias transformation 20] -> 4 x FC 50 (h), a 20-mode mixture head over
         6-D actions, a contact pose (9) from f (pushing has no gripper command); the learned
         temporal loss on f and h; 5 inner steps (clip 30); outer loss mixture NLL + pose MSE

Usage: python3 daml_step_flops.py [small|paper] [--tasks N] [--time N]
Prints one JSON line: {"config", "tasks", "gflop_per_step", and with --time the median ms of
N steps after one warm-up}. `--tasks` changes the meta-batch (the count is linear in it).
"""
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

CONFIGS = {
    'small': dict(B=4, T=20, H=64, W=64, convs=[(16, 2), (16, 2), (16, 1)], hidden=[50, 50],
                  A=7, S=9, BT=20, inner_steps=1, mixture=0, gripper=False, pose=False),
    'paper': dict(B=10, T=40, H=90, W=100,
                  convs=[(64, 2), (64, 2), (64, 2), (64, 1), (64, 1)], hidden=[50] * 4,
                  A=6, S=9, BT=20, inner_steps=5, mixture=20, gripper=False, pose=True),
}
ALPHA = 0.01


def init(key, c):
    ks = iter(jax.random.split(key, 64))
    n = lambda shp, s: jax.random.normal(next(ks), shp) * s
    p = {}
    cin = 3
    for i, (cout, _) in enumerate(c['convs']):
        p[f'c{i}'] = n((cout, cin, 3, 3), 0.1)
        p[f'c{i}b'] = jnp.zeros(cout)
        p[f'c{i}g'] = jnp.ones(cout)
        cin = cout
    fdim = 2 * cin
    p['bt'] = jnp.zeros(c['BT'])
    d = fdim + c['S'] + c['BT']
    for i, hdim in enumerate(c['hidden']):
        p[f'f{i}'] = n((d, hdim), 0.1)
        p[f'f{i}b'] = jnp.zeros(hdim)
        d = hdim
    out = c['mixture'] * (2 * c['A'] + 1) if c['mixture'] else c['A']
    p['fa'] = n((d, out), 0.1)
    p['fab'] = jnp.zeros(out)
    if c['gripper']:
        p['fg'] = n((d, 1), 0.1)
    if c['pose']:
        p['fp'] = n((fdim, 9), 0.1)
    psi = {}
    for name, dim in (('f', fdim), ('h', d)):
        psi[name + 'k1'] = n((32, dim, 10), 0.05)
        psi[name + 'k2'] = n((32, 32, 10), 0.05)
        psi[name + 'k3'] = n((16, 32, 1), 0.05)
    return p, psi


def conv(x, w, b, g, stride):
    y = jax.lax.conv_general_dilated(x, w, (stride, stride), ((1, 1), (1, 1)),
                                     dimension_numbers=('NCHW', 'OIHW', 'NCHW'))
    y = y + b[None, :, None, None]
    m = y.mean(axis=(1, 2, 3), keepdims=True)
    v = y.var(axis=(1, 2, 3), keepdims=True)
    return jax.nn.relu(g[None, :, None, None] * (y - m) / jnp.sqrt(v + 1e-5))


def softargmax(x):
    n, c, h, w = x.shape
    sm = jax.nn.softmax(x.reshape(n, c, h * w), axis=-1).reshape(n, c, h, w)
    xs = jnp.linspace(-1, 1, w)
    ys = jnp.linspace(-1, 1, h)
    return jnp.concatenate([(sm.sum(2) * xs).sum(-1), (sm.sum(3) * ys).sum(-1)], axis=1)


def policy(c, p, img, state):
    x = img
    for i, (_, stride) in enumerate(c['convs']):
        x = conv(x, p[f'c{i}'], p[f'c{i}b'], p[f'c{i}g'], stride)
    f = softargmax(x)
    h = jnp.concatenate([f, state, jnp.broadcast_to(p['bt'], (f.shape[0], c['BT']))], axis=1)
    for i in range(len(c['hidden'])):
        h = jax.nn.relu(h @ p[f'f{i}'] + p[f'f{i}b'])
    return f, h


def conv1d(x, w):
    k = w.shape[-1]
    return jax.lax.conv_general_dilated(x, w, (1,), (((k - 1) // 2, k // 2),),
                                        dimension_numbers=('NCH', 'OIH', 'NCH'))


def learned_loss(psi, f, h):
    total = 0.0
    for name, z in (('f', f), ('h', h)):
        x = jax.nn.relu(conv1d(z.T[None], psi[name + 'k1']))
        x = jax.nn.relu(conv1d(x, psi[name + 'k2']))
        x = conv1d(x, psi[name + 'k3'])
        total = total + jnp.sqrt((x ** 2).sum() + 1e-8)
    return total


def outer_loss(c, p, f, h, act, grip):
    out = h @ p['fa'] + p['fab']
    if c['mixture']:
        k, a = c['mixture'], c['A']
        mu = out[:, :k * a].reshape(-1, k, a)
        log_sigma = out[:, k * a:2 * k * a].reshape(-1, k, a)
        logits = out[:, 2 * k * a:]
        z = (act[:, None, :] - mu) / jnp.exp(log_sigma)
        comp = -0.5 * (z ** 2).sum(-1) - log_sigma.sum(-1)
        loss = -jax.nn.logsumexp(jax.nn.log_softmax(logits) + comp, axis=-1).mean()
    else:
        loss = ((out - act) ** 2).mean()
    if c['gripper']:
        g = (h @ p['fg'])[:, 0]
        loss = loss + jnp.mean(jax.nn.softplus(g) - grip * g)
    if c['pose']:
        loss = loss + ((f[:1] @ p['fp']) ** 2).mean()
    return loss


def make_step(c):
    def task_loss(p, psi, human_img, robot_img, robot_state, robot_act, robot_grip):
        def inner(p):
            f, h = policy(c, p, human_img, jnp.zeros((c['T'], c['S'])))
            return learned_loss(psi, f, h)
        phi = p
        for _ in range(c['inner_steps']):
            g = jax.grad(inner)(phi)
            phi = jax.tree_util.tree_map(lambda a, b: a - ALPHA * jnp.clip(b, -30, 30), phi, g)
        f, h = policy(c, phi, robot_img, robot_state)
        return outer_loss(c, phi, f, h, robot_act, robot_grip)

    def meta_loss(params, batch):
        p, psi = params
        return jax.vmap(task_loss, in_axes=(None, None, 0, 0, 0, 0, 0))(p, psi, *batch).mean()

    @jax.jit
    def step(params, m, v, t, batch):
        loss, g = jax.value_and_grad(meta_loss)(params, batch)
        b1, b2, lr = 0.9, 0.999, 1e-3
        m = jax.tree_util.tree_map(lambda m, g: b1 * m + (1 - b1) * g, m, g)
        v = jax.tree_util.tree_map(lambda v, g: b2 * v + (1 - b2) * g * g, v, g)
        params = jax.tree_util.tree_map(
            lambda p, m, v: p - lr * (m / (1 - b1 ** t)) / (jnp.sqrt(v / (1 - b2 ** t)) + 1e-8),
            params, m, v)
        return params, m, v, loss

    return step


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else 'paper'
    n = int(sys.argv[sys.argv.index('--time') + 1]) if '--time' in sys.argv else 0
    c = dict(CONFIGS[name])
    if '--tasks' in sys.argv:
        c['B'] = int(sys.argv[sys.argv.index('--tasks') + 1])
    params = init(jax.random.PRNGKey(0), c)
    m = jax.tree_util.tree_map(jnp.zeros_like, params)
    v = jax.tree_util.tree_map(jnp.zeros_like, params)
    rng = np.random.default_rng(0)
    B, T = c['B'], c['T']
    batch = (jnp.asarray(rng.random((B, T, 3, c['H'], c['W']), dtype=np.float32)),
             jnp.asarray(rng.random((B, T, 3, c['H'], c['W']), dtype=np.float32)),
             jnp.asarray(rng.random((B, T, c['S']), dtype=np.float32)),
             jnp.asarray(rng.random((B, T, c['A']), dtype=np.float32)),
             jnp.asarray((rng.random((B, T)) > 0.5).astype(np.float32)))
    step = make_step(c)
    compiled = step.lower(params, m, v, 1.0, batch).compile()
    cost = compiled.cost_analysis()
    if isinstance(cost, list):
        cost = cost[0]
    result = {'config': name, 'tasks': B, 'gflop_per_step': round(cost['flops'] / 1e9, 3)}
    if n > 0:
        times = []
        for i in range(n + 1):
            t0 = time.perf_counter()
            params, m, v, loss = compiled(params, m, v, float(i + 1), batch)
            loss.block_until_ready()
            times.append(time.perf_counter() - t0)
        result['ms_per_step_median'] = round(1000 * float(np.median(times[1:])), 1)
    print(json.dumps(result))


if __name__ == '__main__':
    main()
