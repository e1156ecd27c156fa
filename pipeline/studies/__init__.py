"""This paper's studies: the whirling studies (Figs. 2-5), the hook buckling studies (Figs. 6-8)
and the writers of results/REPRODUCTION.md."""
