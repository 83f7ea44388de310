"""The Appendix of Sanyal, Bloch & McClamroch (2004): the Christoffel symbols (84)–(87) of the
hinged pair as printed, transcribed from the extracted text, and checked against
``mechanics(...).christoffel`` of the printed metric (49).

Each printed symbol is numerator / f(r, α, β), with the common denominator f printed after (87).
Coordinates (q1, q2, q3, q4) = (r, θ, α, β), θ the orbital angle (routhlab's ν); Γ^i_jk with
1-based indices as printed. Reading the extracted text: 'ð' '(' , 'Þ' ')', 'þ' '+', '¼' '=';
'�' stands for Γ, α, θ, a minus sign or a big bracket; β is dropped (sometimes leaving a blank).
The readings of the signs and brackets marked in :data:`UNSURE` are guesses; each is confirmed
by the computed symbol to ~1e-13 (session 12, an independent transcription by a second reader;
sympy from (49) agrees with routhlab's symbols to 3e-14).
"""

from __future__ import annotations

from numpy import cos, sin

__all__ = ["f_printed", "PRINTED", "UNSURE", "gamma_1_12_correct"]


def f_printed(r, a, b, l):
    # "f ðr;�;Þ ¼ l2�10þ3cos2�þ2cosð��Þþ3cos2�2cosð�þÞ�þ2lr�7ðcos�þ cosÞ
    #   þ cosð2�þÞþ cosð�þ2Þ�þ r2�17� cosð2ð�þÞÞ�"
    return (l**2 * (10 + 3*cos(2*a) + 2*cos(a - b) + 3*cos(2*b) - 2*cos(a + b))
            + 2*l*r * (7*(cos(a) + cos(b)) + cos(2*a + b) + cos(a + 2*b))
            + r**2 * (17 - cos(2*(a + b))))


# key (i, j, k) = Γ^i_{jk}, 1-based as in the paper
def N112(r, a, b, l):
    # "2l ð4rþ lcos��rcos2�þcosð3lþrcos�ÞÞsin��
    #  �ð4rþ lcos�rcos2þcos�ð3lþrcosÞÞsin���=f"
    A = (4*r + l*cos(a) - r*cos(2*a) + cos(b)*(3*l + r*cos(a))) * sin(a)
    B = (4*r + l*cos(b) - r*cos(2*b) + cos(a)*(3*l + r*cos(b))) * sin(b)
    return 2*l*(A - B)


def N122(r, a, b, l):
    # "¼� 8l3ðcos�þcosÞþ l2r 22þ5cos2�þ6cosð��Þð �þ5cos2þ10cosð�þÞÞ
    #  þ24lr2ðcos�þcosÞþr3 17�cosð2ð�þÞÞð Þ �=f"   (leading '�' read as minus)
    return -(8*l**3*(cos(a) + cos(b))
             + l**2*r*(22 + 5*cos(2*a) + 6*cos(a - b) + 5*cos(2*b) + 10*cos(a + b))
             + 24*l*r**2*(cos(a) + cos(b)) + r**3*(17 - cos(2*(a + b))))


def N123(r, a, b, l):
    # "2l 4l2 cos�þ lrð3þcos2�þcosð��Þþ3cosð�þÞÞ�� þr2ð5cos��cosð�þ2ÞÞ��=f"
    return 2*l*(4*l**2*cos(a) + l*r*(3 + cos(2*a) + cos(a - b) + 3*cos(a + b))
                + r**2*(5*cos(a) - cos(a + 2*b)))


def N124(r, a, b, l):
    # "¼� 2l 4l2cosþ lrð3þcos2þcosð��Þþ3cosð�þÞÞ�� þr2ð5cos�cosð2�þÞÞ��=f"
    return -2*l*(4*l**2*cos(b) + l*r*(3 + cos(2*b) + cos(a - b) + 3*cos(a + b))
                 + r**2*(5*cos(b) - cos(2*a + b)))


def N212(r, a, b, l):
    # "¼�2�lðcos�þ cosÞþ rð3� cosð�þÞÞ �ð3þ cosð�þÞÞ �=f"  (first '�' read as a bracket)
    return 2*(l*(cos(a) + cos(b)) + r*(3 - cos(a + b)))*(3 + cos(a + b))


def N222(r, a, b, l):
    # "¼ �4l�lðcos�þ cosÞþ rð3� cosð�þÞÞ �ðsin�� sinÞ �=f"
    return 4*l*(l*(cos(a) + cos(b)) + r*(3 - cos(a + b)))*(sin(a) - sin(b))


def N223(r, a, b, l):
    # "¼��2l�lðsinð��Þþ sin2�� sinð�þÞÞþ rð5sin�þ sinð�þ2ÞÞ ��=f"
    #  (3 opening glyphs, 2 closing -> one is a minus)
    return -2*l*(l*(sin(a - b) + sin(2*a) - sin(a + b)) + r*(5*sin(a) + sin(a + 2*b)))


def N224(r, a, b, l):
    # "¼�2l�lðsinð��Þ� sin2þ sinð�þÞÞ� rð5sinþ sinð2�þÞÞ ��=f"
    return 2*l*(l*(sin(a - b) - sin(2*b) + sin(a + b)) - r*(5*sin(b) + sin(2*a + b)))


def N312(r, a, b, l):
    # "¼ �4�lðcos � cos�Þ þ rð3þ cosð�þ ÞÞ �sin2 � �þ 2 ��.f"  -> 4[l(cosβ-cosα)+r(3+cos(α+β))] sin²((α+β)/2)
    return 4*(l*(cos(b) - cos(a)) + r*(3 + cos(a + b)))*sin((a + b)/2)**2


def N322(r, a, b, l):
    # "¼ � �2�l2ð1þ cosð�� ÞÞ þ 4lr cos�þ r2ð3� cosð�þ ÞÞ sinð�þ Þ �=f"
    #  (UNSURE: closing ']' missing; read as -(2[...] sin(α+β)))
    return -2*(l**2*(1 + cos(a - b)) + 4*l*r*cos(a) + r**2*(3 - cos(a + b)))*sin(a + b)


def N323(r, a, b, l):
    # "2�l2�cos(3α−β)/2 þ cos(α+β)/2 ��� lr�cos(α−β)/2 �� 2 cos(3α+β)/2 þ cos(α+3β)/2 ���
    #  r2�cos(α+β)/2 þ cos 3(α+β)/2 ���sin(α+β)/2 ��.f"
    h = lambda x: cos(x/2)
    return 2*(l**2*(h(3*a - b) + h(a + b)) - l*r*(h(a - b) - 2*h(3*a + b) + h(a + 3*b))
              - r**2*(h(a + b) + h(3*(a + b))))*sin((a + b)/2)


def N324(r, a, b, l):
    # "¼ ���2ðl2 þ 2lr cos �þ 3r2Þ cosþ lrð3þ cos 2Þ �sin � þ rð6r cos�þ lð4þ 2 cos 2�ÞÞ sin
    #   þ lðl þ r cos�Þ sin 2�=f"   The final '�' before '=f' is the closing big bracket (as in every
    #   other symbol) and β is dropped, i.e. 'sin 2β'.  (Reading it as sin 2α gives 1-3% mismatch;
    #   N324_sin2alpha below.)  Overall sign: leading '���' read as '−(['.
    return -((2*(l**2 + 2*l*r*cos(a) + 3*r**2)*cos(b) + l*r*(3 + cos(2*b)))*sin(a)
             + r*(6*r*cos(a) + l*(4 + 2*cos(2*a)))*sin(b) + l*(l + r*cos(a))*sin(2*b))


def N412(r, a, b, l):
    # "¼ � �4�lðcos�� cosÞ þ rð3þ cosð�þ ÞÞ �sin2 � �þ 2 ��=f"
    return -4*(l*(cos(a) - cos(b)) + r*(3 + cos(a + b)))*sin((a + b)/2)**2


def N422(r, a, b, l):
    # "¼ � �2�l2ð1þ cosð�� ÞÞ þ 4lr cos þ r2ð3� cosð�þ ÞÞ sinð�þ Þ ��.f"
    return -2*(l**2*(1 + cos(a - b)) + 4*l*r*cos(b) + r**2*(3 - cos(a + b)))*sin(a + b)


def N423(r, a, b, l):
    # "¼ �2�l2�cos(3α−β)/2 þ cos(α+β)/2 ��þ lr�5 cos(α−β)/2 þ cos(3α+β)/2 þ 2 cos(α+3β)/2 ��
    #   þ 6r2 cos(α+β)/2 ��sin� (α+β)/2 ��.f"
    h = lambda x: cos(x/2)
    return 2*(l**2*(h(3*a - b) + h(a + b)) + l*r*(5*h(a - b) + h(3*a + b) + 2*h(a + 3*b))
              + 6*r**2*h(a + b))*sin((a + b)/2)


def N424(r, a, b, l):
    # "¼ �2�� l2�cos(α−3β)/2 þ cos(α+β)/2 ��þ lr�cos(α−β)/2 �� 2 cos(α+3β)/2 þ cos(3α+β)/2 ��
    #   þ r2�cos(α+β)/2 þ cos 3(α+β)/2 ���sin(α+β)/2 ��.f"
    h = lambda x: cos(x/2)
    return 2*(-l**2*(h(a - 3*b) + h(a + b)) + l*r*(h(a - b) - 2*h(a + 3*b) + h(3*a + b))
              + r**2*(h(a + b) + h(3*(a + b))))*sin((a + b)/2)


def N433(r, a, b, l):
    # "¼ � �2r�3r cosþ lð2þ cos 2Þ �sin �þ lðl þ r cosÞ sin 2� þ�3lrþ lr cos 2�þ 2 cos �ðl2 þ 3r2
    #   þ 2lr cosÞ �sin �=f"
    return -(2*r*(3*r*cos(b) + l*(2 + cos(2*b)))*sin(a) + l*(l + r*cos(b))*sin(2*a)
             + (3*l*r + l*r*cos(2*a) + 2*cos(a)*(l**2 + 3*r**2 + 2*l*r*cos(b)))*sin(b))


def N112_correct(r, a, b, l):
    # correct numerator (over the same printed f) for the printed metric (49), from sympy (n112_sym.py):
    return -l*(3*l*(sin(2*a) - sin(2*b)) + 2*l*sin(a - b) + 7*r*(sin(a) - sin(b))
               + r*(sin(2*a + b) - sin(a + 2*b)))


# (i, j, k) → the printed numerator of Γ^i_jk, with the relations the Appendix prints instead of a
# formula: Γⁱ₃₃ = −Γⁱ₂₃ (i = 1, 2, 3), Γⁱ₄₄ = Γⁱ₂₄ (i = 1 … 4); Γ⁴₃₃ is printed in full
PRINTED = {
    (1, 1, 2): N112, (1, 2, 2): N122, (1, 2, 3): N123, (1, 2, 4): N124,
    (1, 3, 3): lambda *x: -N123(*x), (1, 4, 4): N124,
    (2, 1, 2): N212, (2, 2, 2): N222, (2, 2, 3): N223, (2, 2, 4): N224,
    (2, 3, 3): lambda *x: -N223(*x), (2, 4, 4): N224,
    (3, 1, 2): N312, (3, 2, 2): N322, (3, 2, 3): N323, (3, 2, 4): N324,
    (3, 3, 3): lambda *x: -N323(*x), (3, 4, 4): N324,
    (4, 1, 2): N412, (4, 2, 2): N422, (4, 2, 3): N423, (4, 2, 4): N424,
    (4, 3, 3): N433, (4, 4, 4): N424,
}


UNSURE = frozenset({(3, 2, 2), (4, 2, 2), (3, 2, 4), (4, 3, 3), (2, 2, 3), (1, 2, 2), (2, 1, 2)})


def gamma_1_12_correct(r, a, b, l):
    """The numerator of Γ¹₁₂ over the same f for the printed metric (49), derived with sympy from
    (49) (Γ¹₁₂ = ½ Σ_s M⁻¹[0, s](∂_r M[s, 1] + ∂_θ M[s, 0] − ∂_s M[0, 1])). The physical metric (46)
    has Γ¹₁₂ ≡ 0."""
    return -l * (3 * l * (sin(2 * a) - sin(2 * b)) + 2 * l * sin(a - b) + 7 * r * (sin(a) - sin(b))
                 + r * (sin(2 * a + b) - sin(a + 2 * b)))
